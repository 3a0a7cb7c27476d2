"""What the dashboard adds to one mode's trainer: run folders named after the mode and the
time, a new run or a checkpoint of its own runs chosen from the browser, the events of
live changes (events.jsonl), and memory given back after a rebuild.

The training itself is `ism_lab.rl.trainer.Trainer`, the same one `ism-lab train` runs,
so a dashboard run is resumed, evaluated and exported by the ordinary commands, and with
no live change it writes the same metrics as `ism-lab train` with the same experiment.

Runs in the trainer process: never imports viser.
"""

from __future__ import annotations

import time
from pathlib import Path

from ism_lab.config import ExperimentConfig
from ism_lab.dashboard.memory import release_memory
from ism_lab.errors import UserError
from ism_lab.files import free_name
from ism_lab.interventions.changes import parse_change
from ism_lab.interventions.schedule import Schedule
from ism_lab.rl.runs import CHECKPOINT_FORMAT, RunDir, load_torch_file
from ism_lab.rl.networks import check_method, same_network
from ism_lab.rl.trainer import Trainer, check_trainable

SOURCE = "ism-lab serve"


def new_run_name(root: Path, mode: str, layout: str) -> str:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return free_name(root, f"{mode}_{Path(layout).stem}_{stamp}")


class TrainingSession:
    def __init__(
        self, cfg: ExperimentConfig, runs_root: Path, device: str | None = None, resume: str | Path | None = None
    ) -> None:
        """A new run, or with `resume` (a checkpoint of a run in `runs_root`: "Train from
        here"'s copy) that run going on with `cfg`, its own experiment."""
        self.root = Path(runs_root)
        self.device = device
        self._trainer: Trainer | None = None  # new_run or continue_run sets it before __init__ returns
        self._cfg = cfg
        if resume is not None:
            self.continue_run(Path(resume))
        else:
            self.new_run(cfg.seed)

    @property
    def trainer(self) -> Trainer:
        """The one trainer (there is one once __init__ has returned)."""
        assert self._trainer is not None
        return self._trainer

    # what the trainer process reports, read from the one trainer
    @property
    def cfg(self) -> ExperimentConfig:
        return self.trainer.cfg

    @property
    def env(self):
        return self.trainer.env

    @property
    def counters(self):
        return self.trainer.counters

    @property
    def run(self) -> RunDir:
        return self.trainer.run

    @property
    def completed(self) -> bool:
        return self.trainer.completed

    @property
    def episodes_total(self) -> int:
        return self.trainer.episodes_total

    def new_run(self, seed: int) -> None:
        """A fresh network and run folder (the previous run is closed with a checkpoint)."""
        cfg = (self._trainer.cfg if self._trainer else self._cfg).model_copy(update={"seed": int(seed)})
        if self._trainer is not None:
            self.close("stopped")
        check_trainable(cfg)  # before a run folder is made (CommNet where no message arrives)
        run = RunDir(new_run_name(self.root, cfg.mode, cfg.layout), root=self.root)
        run.create(cfg.model_dump(mode="json"))
        self._trainer = Trainer(cfg, run, device=self.device, source=SOURCE)

    def continue_run(self, path: Path) -> None:
        """Go on with the run that holds the checkpoint `path` (in the runs folder), with
        this session's experiment, as `ism-lab train --resume` would."""
        run, state = self._own_checkpoint(path)
        self._trainer = Trainer(
            self._cfg,
            run,
            device=self.device,
            checkpoint=(state, path),
            config_to_write=self._cfg.model_dump(mode="json"),
            source=SOURCE,
        )
        self.trainer.run.log(f"dashboard: training goes on from {path.name} at {self.counters.steps} steps")

    def _own_checkpoint(self, path: Path) -> tuple[RunDir, dict]:
        """The run of a checkpoint in this runs folder, and the checkpoint; one clear
        refusal for anything else (the path comes from a browser)."""
        path = Path(path)
        folder = path.parent.parent
        if path.parent.name != "checkpoints" or folder.parent.resolve() != self.root.resolve():
            raise UserError(
                f"{path} is not a checkpoint of a run in {self.root}: the dashboard loads only "
                "its own runs' checkpoints"
            )
        run = RunDir(folder.name, root=self.root)  # and the run's name follows the runs folder's rule
        state = load_torch_file(path, "checkpoint")
        if state.get("format") != CHECKPOINT_FORMAT:
            raise UserError(f"{path.name} is not an ism-lab PPO checkpoint")
        return run, state

    def resume_clock(self) -> None:
        """Paused time is not training time (wall_time, steps/s)."""
        self.trainer.start_clock()

    def update(self) -> dict | None:
        row = self.trainer.update()
        if self.trainer.checkpointed is not None:
            release_memory()  # what hours of updates and live changes left free in the heap
        if self.trainer.completed:
            self.trainer.close("completed")  # the policy, a checkpoint and the summary, now
        return row

    def configure(self, **changes) -> None:
        """Live changes (team_size, layout, comm, occlusion), all checked before any is made."""
        if self.trainer.reconfigure(**changes):
            release_memory()  # the old worlds sit in reference cycles: give their memory back now

    def record_event(self, event: dict) -> dict:
        """events.jsonl: every live change with the step it happened at, so a curve can
        be read against what changed in the world (the trainer's one record of changes)."""
        return self.trainer.record_event(event)

    def apply_change(self, change: dict, **extra) -> tuple[dict, dict]:
        """An intervention in the training worlds (`ism_lab/interventions/changes.py`),
        between two updates like every live change; recorded with `extra` (where it came
        from). Returns its event and the setting it changed (`Trainer.land`). A refusal
        (UserError) changes nothing."""
        self._need_running("a change of the training worlds")
        event, setting = self.trainer.land(parse_change(change), **extra)
        if "n_robots" in setting or "layout" in setting:
            release_memory()  # the worlds were rebuilt: give the old ones' memory back
        return event, setting

    def play_schedule(self, schedule: Schedule) -> None:
        """A schedule played live, its steps counted from now: each entry lands at the first
        update boundary at or past now + its step, as `ism-lab train --schedule` makes it
        (the events record the run's own steps, so `ism-lab schedule --from-run` gives
        the schedule as this run made it). It replaces a schedule still playing."""
        self._need_running("a schedule")
        now = self.counters.steps
        ahead = self.cfg.model_copy(
            update={"ppo": self.cfg.ppo.model_copy(update={"max_steps": self.cfg.ppo.max_steps - now})}
        )
        schedule.check(ahead)
        shifted = [e.model_copy(update={"step": e.step + now}) for e in schedule.entries]
        self.trainer.schedule = Schedule(shifted, schedule.source, schedule.lines)
        self.trainer.counters.schedule_done = 0

    def _need_running(self, what: str) -> None:
        if self.trainer.closed:
            raise UserError(
                f"{self.cfg.mode} has finished its training ({self.counters.steps} steps): {what} needs "
                "a run that goes on (start a new run)"
            )

    # -- checkpoints ----------------------------------------------------------------------------
    def save_checkpoint(self) -> Path:
        path = self.trainer.save_checkpoint()
        if not self.trainer.closed:
            self.trainer.write_summary("running")
        return path

    def load_checkpoint(self, path: str | Path) -> RunDir:
        """Go on from a checkpoint of a run in this dashboard's runs folder (the path comes
        from a browser), as `ism-lab train --resume` goes on from one: the run's metrics
        past that step are dropped, and training continues with today's team, layout and
        network. Every check is made before the running trainer is touched."""
        path = Path(path)
        run, state = self._own_checkpoint(path)
        net_spec = self.trainer.net.spec()
        check_method(state.get("spec") or {}, self.cfg.mode, path.name)  # another method: both named
        if not _fits(state.get("spec"), net_spec):
            raise UserError(
                f"{path.name} holds a network {state.get('spec')} that does not fit mode "
                f"{self.cfg.mode!r} (needs {net_spec})"
            )
        # the new trainer first: if the checkpoint cannot be restored, the running one goes on
        old = self.trainer
        self._trainer = Trainer(
            old.cfg,
            run,
            device=self.device,
            checkpoint=(state, path),
            config_to_write=old.cfg.model_dump(mode="json"),
            source=SOURCE,
        )
        if run.path.resolve() == old.run.path.resolve():
            old.run.close()  # the same run goes on from an earlier point: nothing of the old to keep
        elif not old.closed:
            old.close("stopped")
        self.trainer.run.log(f"dashboard: loaded {path.name} at {self.counters.steps} steps")
        del old
        release_memory()
        return self.run

    def checkpoints(self) -> list[Path]:
        """Every checkpoint of this mode's runs under the runs folder, oldest run first, and
        of the run training now (a copy from "Train from here" keeps its own name)."""
        out = []
        folders = sorted(d for d in self.root.glob(f"{self.cfg.mode}_*") if d.is_dir())
        if self._trainer is not None and self.run.path not in folders:
            folders.append(self.run.path)
        for d in folders:
            out += sorted((d / "checkpoints").glob("ckpt_*.pt"))
        return out

    def write_summary(self, status: str) -> None:
        self.trainer.write_summary(status)

    def close(self, status: str) -> None:
        """Keep what was learned: the partial window, a checkpoint and the summary."""
        if not self.trainer.closed:
            self.trainer.close(status)

    def weights(self) -> dict:
        return self.trainer.weights()


def _fits(spec, net_spec: dict) -> bool:
    """Is `spec` (from a checkpoint the browser picked) the running network's? A checkpoint
    from before methods were recorded fits a network of its shape."""
    try:
        return same_network(spec, net_spec)
    except (KeyError, TypeError, ValueError, AttributeError):
        return False
