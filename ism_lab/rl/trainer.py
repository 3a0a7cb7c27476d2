"""One training run, driven one update at a time: the one trainer of `ism-lab train` (through
`ppo.train`, the loop with the progress bar and Ctrl+C), of every sweep trial, and of the
dashboard, which changes the team, layout, network and occlusion between updates.

    trainer = Trainer(cfg, run)                        a new run in `run` (config.yaml written)
    trainer = Trainer(cfg, run, checkpoint=(state, p)) go on from a checkpoint (`--resume`, Load)
    row = trainer.update()          collect and learn once; the metrics row when a window closed
        = trainer.learn(trainer.collect())
    trainer.reconfigure(team_size=6, layout="office", comm={...}, occlusion=True)
    trainer.save_checkpoint(); trainer.rewind(); summary = trainer.close("stopped")

It owns what a run holds: the network, optimiser, value normalisation, the pipeline that
brings each update's batch (`ism_lab/rl/pipeline.py`: the worlds and the collector, in this
process for `ppo.pipeline: sync`, in a collector process of its own for async), the
annealing, the counters, the NaN guard, the metrics windows, the summary, the checkpoints
and the final policy. It knows nothing of progress bars, signals or viser.

Steps are agent steps: robot decisions summed over robots and worlds (ML-Agents). A NaN/Inf
in an observation, reward, loss or gradient skips the whole update (the network and
optimiser are put back as they were before it), is logged, and so never reaches a
checkpoint.
"""

from __future__ import annotations

import copy
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ism_lab.config import CommConfig
from ism_lab.errors import UserError
from ism_lab.interventions.schedule import Schedule
from ism_lab.methods import METHODS
from ism_lab.rl.fits import SIZE, observation_misfit
from ism_lab.rl.memory import keep_freed_memory
from ism_lab.rl.networks import check_method, make_network, same_network
from ism_lab.rl.normalise import IdentityNorm, RunningMeanStd
from ism_lab.rl.pipeline import AsyncPipeline, Batch, SyncPipeline, make_env
from ism_lab.rl.rollout import EpisodeLog
from ism_lab.rl.runs import RunDir
from ism_lab.rl.update import UpdateStats, decayed, make_optimizer, ppo_update

LOSS_COLUMNS = ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction")


# ----------------------------------------------------------------------------- process settings


def resolve_device(name: str | None) -> torch.device:
    name = name or "auto"
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise UserError("--device cuda: no CUDA device is available to torch here (use --device cpu or auto)")
    if name not in ("cpu", "cuda"):
        raise UserError(f"unknown device {name!r}: use auto, cpu or cuda")
    if name == "cuda":  # the same seed, the same run: cuDNN's deterministic kernels, no autotuning
        torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark = True, False
    return torch.device(name)


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def set_threads(n: int | None, sides: int = 1) -> None:
    """Use every core this process may run on unless the config says otherwise; an
    async run (`sides` = 2: the learner and its collector) gives each side half."""
    if n is None:
        n = usable_cores() // sides
    torch.set_num_threads(max(1, int(n)))


def env_seed(seed: int, steps: int) -> int:
    """World seed for a run (steps = 0) or for a resume at `steps`: fresh, but reproducible."""
    return int(np.random.SeedSequence([seed, steps]).generate_state(1)[0])


def collector_seed(seed: int, steps: int) -> int:
    """The async collector's torch generator (its actions), for a run or a resume at `steps`."""
    return int(np.random.SeedSequence([seed, steps, 1]).generate_state(1)[0])


def check_trainable(cfg) -> None:
    """Refuse, before any folder is written, a run its method cannot learn: CommNet over a
    network on which no message could ever be heard (`ism_lab/ism/relay.py`: late
    messages are lost). A trained CommNet may still be evaluated over such a network."""
    from ism_lab.ism.relay import unheard

    why = unheard(cfg.comm) if METHODS[cfg.mode].messages else None
    if why:
        raise UserError(
            f"mode commnet cannot learn its messages over this network: {why}; train it over a "
            "network where messages arrive in their decision (comm.delay 0, drop and broadcast_drop "
            "below 1) and evaluate it under this one"
        )


# ----------------------------------------------------------------------------- what a checkpoint holds


@dataclass
class Counters:
    steps: int = 0  # agent steps so far
    updates: int = 0
    skipped_updates: int = 0
    wall_time: float = 0.0  # seconds of training, summed over resumes
    next_summary: int = 0
    next_checkpoint: int = 0
    schedule_done: int = 0  # entries of the run's schedule that have landed
    clock: int = 0  # the training worlds' decisions so far: a changing layout's time, which a resume goes on from


def snapshot(net, optimizer, value_norm, counters: Counters) -> dict:
    """Everything a checkpoint holds, as deep copies of plain tensors and numbers (so
    `torch.load(weights_only=True)` can read it back and it stays valid while training
    goes on)."""
    np_state = np.random.get_state()
    assert isinstance(np_state, tuple)  # the legacy global generator's state: (name, keys, pos, ...)
    return {
        "spec": net.spec(),
        "model": copy.deepcopy(net.state_dict()),
        "optimizer": copy.deepcopy(optimizer.state_dict()),
        "value_norm": value_norm.state_dict(),
        "counters": dict(vars(counters)),
        "steps": counters.steps,
        "rng": {
            "torch": torch.get_rng_state(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            # numpy's legacy global state, as tensors (ndarrays are refused by weights_only)
            "numpy": [np_state[0], torch.from_numpy(np_state[1].astype(np.int64)), *map(float, np_state[2:])],
        },
    }


def restore(state: dict, net, optimizer, value_norm, with_rng: bool) -> None:
    net.load_state_dict(state["model"])
    optimizer.load_state_dict(state["optimizer"])
    value_norm.load_state_dict(state["value_norm"])
    if with_rng:
        rng = state["rng"]
        torch.set_rng_state(rng["torch"])
        if rng.get("cuda") and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(rng["cuda"])
        name, keys, pos, has_gauss, cached = rng["numpy"]
        np.random.set_state((name, keys.numpy().astype(np.uint32), int(pos), int(has_gauss), float(cached)))


def policy_record(state: dict, meta: dict) -> dict:
    """What policy.pt holds: enough to rebuild and run the network, nothing to resume."""
    return {
        "spec": state["spec"],
        "model": state["model"],
        "value_norm": state["value_norm"],
        "steps": state["steps"],
        **meta,
    }


# ----------------------------------------------------------------------------- the trainer


class Trainer:
    def __init__(
        self,
        cfg,
        run: RunDir,
        *,
        device: str | None = None,
        checkpoint: tuple[dict, Path] | None = None,
        config_to_write: dict | None = None,
        source: str = "ism-lab train",
        schedule: Schedule | None = None,
    ) -> None:
        """Build the run in `run` (a RunDir whose config.yaml is already written) from the
        ExperimentConfig `cfg`, or continue it from `checkpoint` = (state, path): then every
        check is made before anything is written, and `config_to_write` (a resume that
        extends the steps, a dashboard that goes on with its own settings) goes to
        config.yaml only once they have passed. `source` is the summary's "source".
        `schedule`: the changes to make at their steps (`ism_lab/interventions/`), checked
        here before anything is written; a resumed run makes only those its checkpoint has
        not seen, and goes on from the team, layout and network the checkpoint recorded."""
        self.cfg, self.pc, self.run, self.source = cfg, cfg.ppo, run, source
        keep_freed_memory()  # each minibatch reuses the last one's memory (ism_lab/rl/memory.py)
        self.dev = resolve_device(device or self.pc.device)
        check_trainable(cfg)

        # seeding: torch drives actions and minibatch order, numpy is seeded for any helper
        # that uses the global generator, the worlds get their own seed
        torch.manual_seed(cfg.seed)
        np.random.seed(cfg.seed % 2**32)
        state = checkpoint[0] if checkpoint is not None else None
        self.schedule = schedule
        if schedule is not None:
            cfg = self.cfg = self._schedule_start(cfg, state)

        self.n_envs = self.pc.envs_for(cfg.world.n_robots)
        self.overlap = self.pc.pipeline == "async"
        # async: this process keeps one world, for the shapes and settings; the collector trains n_envs
        steps0 = state["steps"] if state else 0
        clock0 = int(state["counters"].get("clock", 0)) if state else 0
        env = make_env(cfg, 1 if self.overlap else self.n_envs, env_seed(cfg.seed, steps0), clock0)
        self._env0 = env  # until the pipeline holds it
        self.net = make_network(self.pc, env.obs_layout, env.action_nvec, cfg.mode).to(self.dev)
        self.optimizer = make_optimizer(self.net, self.pc)
        self.value_norm = RunningMeanStd() if self.pc.normalize_value else IdentityNorm()
        self.counters = Counters(next_summary=self.pc.summary_freq, next_checkpoint=self.pc.checkpoint_interval)
        if checkpoint is not None:
            self._restore_checkpoint(*checkpoint)
        if config_to_write is not None:
            run.write_config(config_to_write)
        if checkpoint is not None:
            run.truncate_metrics(self.counters.steps)
            run.truncate_events(self.counters.steps)
            run.log(f"resumed from {checkpoint[1].name} at {self.counters.steps} steps")

        self._build_pipeline(env)
        self.window = EpisodeLog()  # robot-episodes since the last metrics row
        self.window_updates: list[UpdateStats] = []
        self.window_lags: list[int] = []  # policy lag of each update in the window
        self.lr = self.clip = self.beta = float("nan")  # this update's annealed values
        self.timing = {"collect_s": 0.0, "update_s": 0.0}
        self.skipped: str | None = None  # why the last update was skipped, if it was
        self.checkpointed: Path | None = None  # the checkpoint the last update saved, if any
        self.final_avg = self.best_avg = float("nan")
        self.episodes_total = 0
        for row in run.read_metrics():
            r = row.get("avg_reward", float("nan"))
            if math.isfinite(r):
                self.final_avg, self.best_avg = r, r if not math.isfinite(self.best_avg) else max(self.best_avg, r)
            if math.isfinite(row.get("episodes", float("nan"))):
                self.episodes_total += int(row["episodes"])
        run.open_loggers(cfg, purge_step=self.counters.steps + 1 if state is not None else None)
        self.boundary = snapshot(self.net, self.optimizer, self.value_norm, self.counters)  # last whole update
        self.completed = self.counters.steps >= self.pc.max_steps
        self.closed = False
        # the schedule's changes as they land, each (its event, the setting it changed): the dashboard takes them
        self.landed: list[tuple[dict, dict]] = []
        if self._land_due():  # a schedule's changes at step 0: before the first rollout
            self.boundary = snapshot(self.net, self.optimizer, self.value_norm, self.counters)
        self.start_clock()
        self.write_summary("running")

    def _schedule_start(self, cfg, state: dict | None):
        """The config a schedule goes on from, checked: a resumed run's setting is the one
        its checkpoint recorded (config.yaml may hold changes made after it), and only
        the entries still to come are checked against it."""
        assert self.schedule is not None
        setting = (state or {}).get("setting")
        if setting:
            world = cfg.world.model_copy(
                update={
                    "n_robots": setting["n_robots"],
                    "sensing": cfg.world.sensing.model_copy(update={"occlusion": setting["occlusion"]}),
                }
            )
            cfg = cfg.model_copy(
                update={"layout": setting["layout"], "world": world, "comm": CommConfig(**setting["comm"])}
            )
        done = int((state or {}).get("counters", {}).get("schedule_done", 0))
        self.schedule.check(cfg, start=done)
        return cfg

    def _restore_checkpoint(self, state: dict, path: Path) -> None:
        spec, obs_dim = state.get("spec", {}), int(self._env0.obs_dim)
        other_size = observation_misfit(spec, obs_dim) == SIZE
        sizes = (
            (
                f"; it was trained on observations of size {spec.get('obs_dim')}, but mode {self.cfg.mode!r} with "
                f"this config gives {obs_dim}"
            )
            if other_size
            else ""
        )
        check_method(spec, self.cfg.mode, f"checkpoint {path}", sizes)
        if other_size:
            raise UserError(
                f"checkpoint {path} was trained on observations of size {spec.get('obs_dim')}, "
                f"but mode {self.cfg.mode!r} with this config gives {obs_dim}; resume with the run's "
                "own mode and ISM settings"
            )
        if not same_network(spec, self.net.spec()):
            raise UserError(
                f"checkpoint {path} holds a network {spec} that does not match the config's {self.net.spec()}"
            )
        try:
            restore(state, self.net, self.optimizer, self.value_norm, with_rng=True)
            self.counters = Counters(**state["counters"])
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise UserError(f"checkpoint {path} is corrupt ({type(exc).__name__}: {exc})") from None

    def _build_pipeline(self, env) -> None:
        """The worlds, collector and buffers: about `buffer_size` agent steps per update
        whatever the team."""
        self.batch_steps = self.n_envs * self.cfg.world.n_robots * self.pc.time_horizon
        build = lambda cfg, n_envs, seed, clock: make_env(cfg, n_envs, seed, clock)  # noqa: E731 - looked up when called
        self.pipeline: AsyncPipeline | SyncPipeline
        if self.overlap:
            steps = self.counters.steps
            self.pipeline = AsyncPipeline(
                self.cfg,
                self.n_envs,
                env_seed(self.cfg.seed, steps),
                collector_seed(self.cfg.seed, steps),
                self.net,
                self.value_norm,
                env,
                self.dev,
                build,
                self.counters.clock,
            )
            self.run.log(f"async pipeline: collector process {self.pipeline.collector_pid}")
        else:
            self.pipeline = SyncPipeline(env, self.net, self.value_norm, self.pc, self.dev, build)
        del self._env0

    @property
    def env(self):
        """The training worlds (async: this process's one-world copy of them)."""
        return self.pipeline.env

    @property
    def buf(self):
        return getattr(self.pipeline, "buf", None)

    @property
    def meta(self) -> dict:
        """What the policy and every checkpoint say about the problem they were trained on."""
        return {
            "mode": self.cfg.mode,
            "layout": self.cfg.layout,
            "n_robots": self.cfg.world.n_robots,
            "obs_dim": int(self.env.obs_dim),
            "seed": self.cfg.seed,
            "config_name": self.cfg.name,
        }

    def start_clock(self) -> None:
        """From now on is training time (wall_time, steps/s); a pause before it is not."""
        self.t_last = time.perf_counter()
        self.window_start = (self.counters.steps, self.t_last)

    # -- one update ----------------------------------------------------------------------------
    def update(self, after_collect=None) -> dict | None:
        """Collect one batch and learn from it. Returns the metrics row when a summary
        window closed, else None. `after_collect()` runs between the two (where
        `ism-lab train` raises a pending Ctrl+C)."""
        batch = self.collect()
        if after_collect is not None:
            after_collect()
        return self.learn(batch)

    def collect(self) -> Batch:
        """Steps 1-2: anneal, then the batch of n_envs * n_robots * horizon agent steps.
        Sync: collected now, with the current policy. Async: the one collected while the
        last update ran, with the weights from before it (lag 1); the next is started
        here, with the current weights, to be collected while this one is learned."""
        pc, c = self.pc, self.counters
        # 1. anneal: ML-Agents decays from the step count at the start of the update
        self.lr = decayed(pc.learning_rate_schedule, pc.learning_rate, pc.learning_rate_min, c.steps, pc.max_steps)
        self.clip = decayed(pc.epsilon_schedule, pc.epsilon, pc.epsilon_min, c.steps, pc.max_steps)
        self.beta = decayed(pc.beta_schedule, pc.beta, pc.beta_min, c.steps, pc.max_steps)
        for group in self.optimizer.param_groups:
            group["lr"] = self.lr
        # 2. the batch (the weights' version is the count of updates made)
        t0 = time.perf_counter()
        batch = self.pipeline.next_batch(c.updates)
        self.t_collected = time.perf_counter()
        self.timing["collect_s"] += self.t_collected - t0
        return batch

    def learn(self, batch: Batch) -> dict | None:
        """Steps 3-5 on the batch `collect` gave: GAE, the epochs, the bookkeeping."""
        pc, c, buf = self.pc, self.counters, batch.buf
        # 3-4. GAE and the clipped-objective epochs (skipped on NaN/Inf)
        stats = None
        if buf.finite:
            stats = ppo_update(
                self.net, self.optimizer, self.pipeline.dist, self.value_norm, buf, pc, self.clip, self.beta
            )
        self.skipped = None
        if stats is None:
            restore(self.boundary, self.net, self.optimizer, self.value_norm, with_rng=False)
            c.skipped_updates += 1
            why = "observation or reward" if not buf.finite else "loss or gradient"
            self.skipped = f"skipped update at {c.steps} steps: NaN/Inf in {why}"
            self.run.log(self.skipped)
        else:
            self.window_updates.append(stats)
            self.window_lags.append(batch.lag)
            c.updates += 1

        now = time.perf_counter()
        self.timing["update_s"] += now - self.t_collected
        c.wall_time += now - self.t_last
        self.t_last = now
        c.steps += self.batch_steps
        c.clock = batch.clock
        self.window.merge(batch.log)  # only now: an interrupted rollout never reaches the metrics
        self.episodes_total += sum(len(v) for v in batch.log.episodes["reward"])

        # 5. bookkeeping at update boundaries
        row = None
        if c.steps >= c.next_summary:
            row = self._close_window()
            c.next_summary = (c.steps // pc.summary_freq + 1) * pc.summary_freq
        due = c.steps >= c.next_checkpoint
        if due:
            c.next_checkpoint = (c.steps // pc.checkpoint_interval + 1) * pc.checkpoint_interval
        self.completed = c.steps >= pc.max_steps
        self._land_due()  # the schedule's changes due here, before the next rollout
        self.boundary = snapshot(self.net, self.optimizer, self.value_norm, c)
        self.checkpointed = None
        if due:
            self.checkpointed = self.save_checkpoint()
            self.write_summary("running")
        return row

    def _close_window(self) -> dict:
        """The metrics row of the window since the last one (appended to the run's files)."""
        c, ep, now = self.counters, self.window.take(), time.perf_counter()
        row = {
            "steps": c.steps,
            "wall_time": round(c.wall_time, 3),
            "avg_reward": ep["reward"],
            "episode_length": ep["length"],
            "packages": ep["packages"],
            "trash_cleaned": ep["trash_cleaned"],
            "robots_shot": ep["robots_shot"],
            "trash_touched": ep["trash_touched"],
            "episodes": ep["episodes"],
            "step_reward": ep["step_reward"],
            "learning_rate": self.lr,
            "beta": self.beta,
            "epsilon": self.clip,
            "skipped_updates": c.skipped_updates,
            "steps_per_s": (c.steps - self.window_start[0]) / max(now - self.window_start[1], 1e-9),
        }
        for k in LOSS_COLUMNS:
            vals = [getattr(u, k) for u in self.window_updates]
            row[k] = float(np.mean(vals)) if vals else float("nan")
        row["policy_lag"] = float(np.mean(self.window_lags)) if self.window_lags else float("nan")
        self.run.append_metrics(row)
        self.window_updates.clear()
        self.window_lags.clear()
        self.window_start = (c.steps, now)
        if math.isfinite(row["avg_reward"]):
            self.final_avg = row["avg_reward"]
            self.best_avg = (
                row["avg_reward"] if not math.isfinite(self.best_avg) else max(self.best_avg, row["avg_reward"])
            )
        return row

    # -- live changes --------------------------------------------------------------------------
    def apply(self, change) -> dict:
        """One intervention (`ism_lab/interventions/changes.py`), between two updates: checked
        against the run as it is (a refusal changes nothing), then the config changes it
        asks for (`reconfigure`), then its edit of the training worlds. Returns its event
        (what events.jsonl records: the change and how many worlds took it)."""
        from ism_lab.interventions.changes import Setting

        change.check(Setting.of(self.cfg))
        asked = change.reconfigure(self.cfg)
        if asked:
            self.reconfigure(**asked)
        landed = self.pipeline.edit(change)
        event = change.event()
        if landed is not None:
            event.update(landed.as_event())
        return event

    def land(self, change, **extra) -> tuple[dict, dict]:
        """`apply` the change and record its event with `extra` (where it came from).
        Returns (the event as written, the part of `setting()` it changed, as it is now):
        what one who keeps a copy of the setting (the dashboard) takes, and only that, so
        the rest of the copy stays as its keeper last set it."""
        before = self.setting()
        event = self.record_event({**self.apply(change), **extra})
        return event, {k: v for k, v in self.setting().items() if v != before[k]}

    def _land_due(self) -> bool:
        """Apply the schedule's entries due at this step (none once the run is complete:
        no rollout follows); each is an event. Returns whether any landed."""
        sched, c = self.schedule, self.counters
        landed = False
        while sched is not None and not self.completed and c.schedule_done < len(sched):
            entry = sched.entries[c.schedule_done]
            if entry.step > c.steps:
                break
            self.landed.append(self.land(entry.change, scheduled=entry.step, entry=c.schedule_done, source="schedule"))
            c.schedule_done += 1
            landed = True
        return landed

    def record_event(self, event: dict) -> dict:
        """A change, with the step and training time it landed at, in the run's events.jsonl
        (and TensorBoard's text). Returns the line as written."""
        row = {
            "step": self.counters.steps,
            "wall_time": round(self.counters.wall_time, 3),
            "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
            **event,
        }
        self.run.append_event(row)
        return row

    def reconfigure(
        self,
        team_size: int | None = None,
        layout: str | None = None,
        comm: dict | None = None,
        occlusion: bool | None = None,
    ) -> bool:
        """Live changes between updates, all checked before any is made (a refusal changes
        nothing). A new team or layout rebuilds the worlds (the network and optimiser go
        on); a new network or occlusion alone retargets the running worlds, so their
        episodes go on. A smaller team without a network takes its leaving robots'
        offline marks with it. Returns whether the worlds were rebuilt."""
        from ism_lab.config import validate_section
        from ism_lab.layouts import load_layout

        update, world = {}, self.cfg.world
        if layout is not None and layout != self.cfg.layout:
            load_layout(layout, floor=world.floor)  # refuse a bad layout before changing anything
            update["layout"] = layout
        if team_size is not None and int(team_size) != world.n_robots:
            world = world.model_copy(update={"n_robots": int(team_size)})
        if occlusion is not None and bool(occlusion) != world.sensing.occlusion:
            world = world.model_copy(
                update={"sensing": world.sensing.model_copy(update={"occlusion": bool(occlusion)})}
            )
        if world is not self.cfg.world:
            update["world"] = world
        if comm is not None:
            new_comm = validate_section(CommConfig, comm, "comm")
            if new_comm != self.cfg.comm:
                update["comm"] = new_comm
        elif world.n_robots < self.cfg.world.n_robots:
            # robots that leave take their offline marks with them (CommConfig.for_team), as
            # a schedule's team_size and the env's remove_robot do: a smaller team is not
            # refused for a mark that means nothing once its robot is gone
            fits, left = self.cfg.comm.for_team(world.n_robots)
            if left:
                update["comm"] = fits
        if not update:
            return False
        cfg = self.cfg.model_copy(update=update)
        cfg.comm.check_team(cfg.world.n_robots)
        rebuild = "layout" in update or cfg.world.n_robots != self.cfg.world.n_robots
        self.cfg = cfg
        if rebuild:
            self.n_envs = self.pc.envs_for(cfg.world.n_robots)
            self.batch_steps = self.n_envs * cfg.world.n_robots * self.pc.time_horizon
            # the new worlds go on at the old ones' time: a door keeps its phase through a new team
            self.pipeline.rebuild(cfg, self.n_envs, env_seed(cfg.seed, self.counters.steps), self.counters.clock)
        else:
            self.pipeline.retarget(cfg)
        self.run.write_config(cfg.model_dump(mode="json"))  # what eval and resume rebuild from
        return rebuild

    # -- checkpoints, summary, the end ---------------------------------------------------------
    def setting(self) -> dict:
        """What the worlds run with of what a live change can change: the team, the layout,
        ISM-Shared's network and occlusion, as plain values (a checkpoint's `setting`; the
        dashboard's state follows it)."""
        return {
            "n_robots": self.cfg.world.n_robots,
            "layout": self.cfg.layout,
            "comm": self.cfg.comm.model_dump(mode="json"),
            "occlusion": self.cfg.world.sensing.occlusion,
        }

    def save_checkpoint(self) -> Path:
        """The state at the last whole update, as `--resume` reads it, with the setting the
        worlds had there (a schedule's resume goes on from it)."""
        return self.run.save_checkpoint(
            {**self.boundary, **self.meta, "setting": self.setting()}, keep=self.pc.keep_checkpoints
        )

    def rewind(self) -> None:
        """Back to the last whole update (an update may have been cut in half by a Ctrl+C),
        random generators included: exactly the state a periodic checkpoint takes there.
        (Only `close` may follow: an async run's buffer in flight is not rewound.)"""
        restore(self.boundary, self.net, self.optimizer, self.value_norm, with_rng=True)
        self.counters = Counters(**self.boundary["counters"])
        self.completed = self.counters.steps >= self.pc.max_steps

    def write_summary(self, status: str) -> dict:
        c = self.counters
        ckpts = self.run.checkpoints()
        out = {
            "status": status,
            "name": self.run.name,
            "steps": c.steps,
            "updates": c.updates,
            "skipped_updates": c.skipped_updates,
            "wall_time": round(c.wall_time, 3),
            "steps_per_s": c.steps / c.wall_time if c.wall_time > 0 else None,
            "final_avg_reward": self.final_avg,
            "best_avg_reward": self.best_avg,
            "device": str(self.dev),
            "n_envs": self.n_envs,
            "batch_steps": self.batch_steps,
            "torch_threads": torch.get_num_threads(),
            "pipeline": self.pc.pipeline,
            "session": {k: round(v, 3) for k, v in self.timing.items()},
            "source": self.source,
            **self.meta,
            "comm": self.cfg.comm.model_dump(mode="json"),
            "occlusion": self.cfg.world.sensing.occlusion,
            "checkpoint": ckpts[-1].name if ckpts else None,
        }
        self.run.write_summary(out)
        return out

    def close(self, status: str) -> dict:
        """Keep what was learned: the partial window, a checkpoint, the policy (a completed
        run) and the summary ("completed" once max_steps is reached, else `status`).
        Returns the summary. The trainer is done with its run folder after this."""
        self.pipeline.close()  # an async run's collector first: the cores are free for what follows
        if self.counters.steps > self.window_start[0] or self.window_updates:
            self._close_window()
        self.save_checkpoint()
        if self.completed:
            self.run.save_policy(policy_record(self.boundary, self.meta))
        summary = self.write_summary("completed" if self.completed else status)
        self.run.close()
        self.closed = True
        return summary

    def fail(self, exc: BaseException) -> None:
        """Something went wrong mid-run (a bug, out of memory): say so in the run folder;
        the last periodic checkpoint stays the resume point."""
        self.pipeline.close()
        self.run.log(f"failed at {self.counters.steps} steps: {type(exc).__name__}: {exc}")
        self.write_summary("failed")
        self.run.close()
        self.closed = True

    def set_threads(self, n: int) -> None:
        """Torch threads of this process and, async, of its collector (its next buffer on)."""
        self.pipeline.set_threads(n)

    def weights(self) -> dict:
        """The current policy's weights as numpy arrays (for a viewer in another process)."""
        return {
            "spec": self.net.spec(),
            "steps": self.counters.steps,
            "state": {k: v.detach().cpu().numpy().copy() for k, v in self.net.state_dict().items()},
        }
