"""The controllers of the Train, World and Export tabs: validate, apply to the live
world and the state, tell the trainers, record the change. Every handler runs on the
loop thread (see server.py), and raises `UserError` for input that cannot be used,
which the loop turns into a notification in the browser that sent it.

A handler is `handler(self, client, **args)`; `command_table.py` says which command
each one applies.
"""

from __future__ import annotations

import threading
from collections.abc import Collection
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ism_lab.config import MODES, CommConfig
from ism_lab.dashboard import export as export_mod
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.context import Context, Controller
from ism_lab.dashboard.inputs import whole
from ism_lab.dashboard.ism_panel import LAYERS
from ism_lab.dashboard.network import format_offline, offline_after_team
from ism_lab.dashboard.settings import GUI_MAX_TEAM, MODE_LABELS, OVERLAYS, TOOL_TARGETS, TOOLS
from ism_lab.dashboard.trainer_messages import TrainerCommand
from ism_lab.errors import UserError
from ism_lab.layouts import load_layout

if TYPE_CHECKING:
    from ism_lab.dashboard.live_world import LiveWorld
    from ism_lab.dashboard.network_actions import NetworkController


class TrainController(Controller):
    """The Train tab: mode, team, layout, speed, pause, seed, runs and checkpoints; and
    starting the trainers where the dashboard was opened with `--watch`."""

    def __init__(self, ctx: Context) -> None:
        super().__init__(ctx)
        self.cfg = ctx.cfg
        self.exp = ctx.experiments.base
        self.history = ctx.history
        self.panels = ctx.panels
        self.runs_root = ctx.runs_root
        self.mode_experiment = ctx.experiments.for_mode
        self.checkpoint_paths: dict[str, dict[str, str]] = {m: {} for m in MODES}  # per mode: label -> file

    def _apply_trainers(self) -> None:
        """Start, pause and resume trainers to match the state, once training was started."""
        if self.state.theatre.training_started:
            self.trainers.apply(self.state.mode, self.state.paused, self.state.train_all)

    def set_mode(self, client, value) -> None:
        if value not in MODES:
            raise UserError(f"unknown mode {value!r}; use one of {', '.join(MODES)}")
        if value == self.state.mode:
            return
        self.mode_experiment(value)  # refuses an experiment this mode cannot run, before anything changes
        previous, before = self.state.mode, self.state.setting
        self.state.mode = value
        self.live.set_mode(value)
        self.live.follow(before, self.state.setting)  # a schedule may have changed one mode's alone
        self._apply_trainers()
        self.trainers.record_event(MODES, kind="mode", shown=value, previous=previous)
        self._show_checkpoints()

    def set_team_size(self, client, value) -> None:
        n = whole("team size", value, 1, GUI_MAX_TEAM)
        if n == self.state.team_size and n == self.live.n_robots:
            return
        # Robots that leave the team take their offline marks with them (network.py).
        old_comm = self.live.env.comm
        comm, left = offline_after_team(CommConfig(**self.state.comm), n)
        if left:
            self.live.set_comm(comm)  # a subset of the marks: fits the current team too
        try:
            self.live.set_team_size(n)
        except Exception:
            if left:
                self.live.set_comm(old_comm)  # as it was: never half-changed
            raise
        self.state.team_size = n
        if left:
            self.state.comm = comm.model_dump(mode="json")
            # one message: the trainer rebuilds once, for the new team with its network
            self.trainers.broadcast(TrainerCommand.CONFIGURE, team_size=n, comm=self.state.comm)
            self.trainers.record_event(MODES, kind="team_size", value=n, offline=comm.offline, offline_left=left)
            self.notify(
                client,
                f"robot{'s' if len(left) > 1 else ''} {format_offline(left)} left the team, so "
                f"{'they are' if len(left) > 1 else 'it is'} no longer marked offline"
                + (f" (still offline: {format_offline(comm.offline)})" if comm.offline else ""),
            )
        else:
            self.trainers.broadcast(TrainerCommand.CONFIGURE, team_size=n)
            self.trainers.record_event(MODES, kind="team_size", value=n)

    def _adopt(self, mode: str, changed: dict, keep: Collection[str] = ()) -> bool:
        """A change landed in `mode`'s training worlds (a schedule, a click, another
        browser's command) and changed `changed` of its trainer's setting
        (`Trainer.land`): the state takes it for that mode, and where the mode is on
        screen the live world follows and the controls show it (the loop's
        `show_state`, as after any command). Nothing goes back to the trainers: they
        have it already. `keep`: fields the dashboard set after the change, in a
        CONFIGURE still on its way to the trainer (`trainer_process.InFlight`), which
        will overwrite the change's value there, so the state keeps its own. Returns
        whether the state changed."""
        before = self.state.settings[mode]
        after = replace(before.adopted(changed), **{f: getattr(before, f) for f in keep})
        if after == before:
            return False  # what the dashboard sent, come back
        self.state.adopt(mode, after)
        if mode == self.state.mode:
            self.live.follow(before, after)
        return True

    def set_layout(self, client, value) -> None:
        load_layout(value, floor=self.exp.world.floor)  # UserError for an unknown or broken one
        if value == self.state.layout:
            return
        self.live.set_layout(value)
        self.state.layout = value
        self.trainers.broadcast(TrainerCommand.CONFIGURE, layout=value)
        self.trainers.record_event(MODES, kind="layout", value=value)

    def toggle_pause(self, client) -> None:
        """Pause / Resume; before anything trains (--watch), the button is Start training."""
        if not self.state.theatre.training_started:
            self._start_training(client)
            return
        self.set_paused(client, not self.state.paused)

    def set_paused(self, client, value: bool = True) -> None:
        if not self.state.theatre.training_started:
            if not value:
                self._start_training(client)
            return
        self.state.paused = bool(value)
        self._apply_trainers()
        self.trainers.record_event([self.state.mode], kind="pause" if self.state.paused else "resume")

    def set_train_all(self, client, value) -> None:
        if value:
            for mode in MODES:
                self.mode_experiment(mode)  # every mode must be able to train with this experiment
        self.state.train_all = bool(value)
        self._apply_trainers()

    def set_speed(self, client, value) -> None:
        v = float(value)
        if not 0 < v <= 64:
            raise UserError(f"watch speed must be between 0 and 64 times real time, got {value!r}")
        self.state.speed = v

    def set_seed(self, client, value) -> None:
        self.state.seed = whole("seed", value, 0, 2**31 - 1, hi_text="2^31-1")
        self.live.reset(self.state.seed)
        self.trainers.record_event([self.state.mode], kind="seed", value=self.state.seed)

    def start_new_run(self, client) -> None:
        if not self.state.theatre.training_started:
            self._start_training(client)  # the first run is a new one
            return
        self.trainers.send(self.state.mode, TrainerCommand.NEW_RUN, seed=self.state.seed, client=_cid(client))
        self.history.replace(self.state.mode, [])

    def save_checkpoint(self, client) -> None:
        self._need_training()
        self.trainers.send(self.state.mode, TrainerCommand.SAVE, client=_cid(client))

    def select_checkpoint(self, client, value) -> None:
        self.state.checkpoint = value

    def load_checkpoint(self, client, path: str | None = None) -> None:
        label = path or self.state.checkpoint
        full = self.checkpoint_paths[self.state.mode].get(label, label) if label is not None else None
        if not full or not Path(full).is_file():
            raise UserError("no checkpoint selected: save one first, then pick it in the list")
        self._need_training()
        self.trainers.send(self.state.mode, TrainerCommand.LOAD, path=full, client=_cid(client))

    def _start_training(self, client) -> None:
        """The trainers start (with --watch they wait until asked), and the scene shows them."""
        s = self.state
        s.theatre.training_started = True
        s.paused = False
        self.trainers.apply(s.mode, s.paused, s.train_all)
        for mode in self.cfg.start_modes:
            self.trainers.ensure(mode)
        if self.stage.shown is not self.stage.training:
            self._show(self.stage.training, client)
        self.notify(client, f"Training {MODE_LABELS[s.mode]} in {self.runs_root}")

    def _show_checkpoints(self, select: str | None = None) -> None:
        mode = self.state.mode
        paths = self.trainers.info[mode].checkpoints
        labels = {f"{Path(p).parent.parent.name}/{Path(p).stem}": p for p in paths}
        self.checkpoint_paths[mode] = labels
        chosen = next((k for k, v in labels.items() if v == select), None) or (list(labels)[-1] if labels else None)
        self.panels.show_checkpoints(list(labels), chosen)
        self.state.checkpoint = chosen


class WorldController(Controller):
    """The World tab and clicks on the scene: the tools edit the live world on screen, the
    training worlds of the mode on screen, or both (`state.tool_target`).

    An edit of the training worlds is an intervention (`ism_lab/interventions/changes.py`)
    sent to the trainer, which makes it between two updates, before its next rollout,
    and records it in its run's events.jsonl. It is checked here first, by the rules the
    trainer applies, and the live world's part is made before it is sent: a click either
    world cannot take is refused with a notification and changes neither. Items go to
    the mode on screen's trainer; a robot placed or removed changes the team, which the
    dashboard keeps the same for every mode, so it goes to every trainer."""

    def __init__(self, ctx: Context, network: NetworkController) -> None:
        super().__init__(ctx)
        self.network = network
        self.experiments = ctx.experiments
        self.last_click: tuple[float, float] | None = None  # floor point of the latest click (tests wait for it)

    def set_tool(self, client, value) -> None:
        if value not in TOOLS.values():
            raise UserError(f"unknown tool {value!r}")
        self.state.tool = value

    def set_tool_target(self, client, value) -> None:
        if value not in TOOL_TARGETS.values():
            raise UserError(f"unknown target {value!r}; use one of {', '.join(TOOL_TARGETS.values())}")
        self.state.tool_target = value

    def set_overlay(self, client, value) -> None:
        self.state.overlay = value if value in OVERLAYS.values() else None

    def set_overlay_layer(self, client, value) -> None:
        if value not in LAYERS:
            raise UserError(f"unknown ISM layer {value!r}")
        self.state.overlay_layer = value

    def click(self, client, origin, direction, tool: str | None = None) -> None:
        xy = floor_point(origin, direction)
        self.last_click = (float(xy[0]), float(xy[1]))
        tool = tool or self.state.tool
        world = self._editable_world()  # first: the arena's floors lie beyond the live floor's edges
        h = self.stage.geom.floor / 2
        if abs(xy[0]) > h or abs(xy[1]) > h:
            raise UserError(f"click at ({xy[0]:.1f}, {xy[1]:.1f}) is outside the floor [-{h:g}, {h:g}]^2")
        training = world is self.live  # only the training world's edits are the runs' events
        if tool == "offline":
            if not training:
                raise UserError(
                    "the offline tool sets the training network (Network tab); a watched policy "
                    "plays on its own network: go back to training to use it"
                )
            self.network._toggle_offline(client, xy)  # the network: the live world and every trainer
            return
        live, trained = self._targets(training)
        x, y = round(float(xy[0]), 2), round(float(xy[1]), 2)
        if tool == "remove":
            picked = world.nearest(xy)
            if picked is None:
                raise UserError("nothing to remove")
            kind, index = picked
            change = {"kind": "remove", "object": kind, **({"robot": index} if kind == "robot" else {"x": x, "y": y})}
        else:
            if tool == "robot" and live and world.n_robots >= GUI_MAX_TEAM:
                raise UserError(f"the live world already has {GUI_MAX_TEAM} robots (the most the dashboard runs)")
            if tool == "robot" and trained and self.state.team_size >= GUI_MAX_TEAM:
                raise UserError(f"the team already has {GUI_MAX_TEAM} robots (the most the dashboard runs)")
            change = {"kind": "place", "object": tool, "x": x, "y": y}
        if trained:
            self._check_training(change)  # before anything changes: a refusal leaves both as they were
        if live:
            if tool == "remove":
                world.remove_nearest(xy)
            else:
                world.place(tool, xy)
        if trained:
            self._send_training(client, change, live)
        elif training:  # the live world alone: an event of the run, which its training never saw
            self.trainers.record_event([self.state.mode], **change, target="live")
        if live and training and tool == "remove" and change["object"] == "robot":
            self.network._follow_live_comm(reason=f"robot {change['robot']} removed")

    def respawn_items(self, client) -> None:
        world = self._editable_world()
        live, trained = self._targets(world is self.live)
        change = {"kind": "respawn_items"}
        if live:
            world.respawn_items()
        if trained:
            self._send_training(client, change, live)
        elif world is self.live:
            self.trainers.record_event([self.state.mode], **change, target="live")

    def play_schedule(self, client, path: str | None = None) -> None:
        """A schedule file played on the mode on screen's training worlds from now on: its
        steps count from the trainer's step when it arrives (`TrainingSession.play_schedule`)."""
        from ism_lab.interventions.schedule import load_schedule

        path = (path or self.state.schedule_file or "").strip()
        if not path:
            raise UserError("no schedule file: type its path in Schedule file first")
        self._need_training()
        schedule = load_schedule(path)  # a ConfigError naming the line
        cfg = self.experiments.for_mode(self.state.mode)
        steps = int(self.trainers.info[self.state.mode].status.get("steps") or 0)
        schedule.check(
            cfg.model_copy(update={"ppo": cfg.ppo.model_copy(update={"max_steps": cfg.ppo.max_steps - steps})})
        )
        self.state.schedule_file = path
        self.trainers.send(
            self.state.mode, TrainerCommand.SCHEDULE, text=Path(path).read_text(), source=path, client=_cid(client)
        )

    def set_schedule_file(self, client, value) -> None:
        self.state.schedule_file = str(value).strip() or None

    def _targets(self, training: bool) -> tuple[bool, bool]:
        """(the live world, the training worlds): which the World tab's tools act on. A watched
        policy's world is not a training world: its edits stay in it."""
        target = self.state.tool_target
        if not training:
            if target == "training":
                raise UserError(
                    "the tools are set to act on the training worlds, and the scene shows a watched "
                    "policy: go back to training, or set Tools act on to the live world"
                )
            return True, False
        if target != "live":
            self._need_training()
        return target != "training", target != "live"

    def _check_training(self, change: dict) -> None:
        """The intervention against the training worlds as the trainer will check it."""
        from ism_lab.interventions.changes import Setting, parse_change

        try:
            parsed = parse_change(change)
        except ValueError as exc:
            raise UserError(f"the training worlds cannot take this: {exc}") from None
        try:
            parsed.check(Setting.of(self.experiments.for_mode(self.state.mode)))
        except UserError as exc:
            raise UserError(f"the training worlds cannot take this: {exc}") from None

    def _send_training(self, client, change: dict, live: bool) -> None:
        target = "both" if live else "training"
        if change.get("object") == "robot":  # a team change: it goes to every mode's team
            for mode, s in self.state.settings.items():
                if change["kind"] == "place":
                    self.state.adopt(mode, replace(s, team_size=s.team_size + 1))
                else:
                    comm = CommConfig(**s.comm).without_robot(int(change["robot"]))
                    self.state.adopt(mode, replace(s, team_size=s.team_size - 1, comm=comm.model_dump(mode="json")))
            for mode in self.trainers.procs:
                self.trainers.broadcast_to(
                    mode, TrainerCommand.CHANGE, change=change, target=target, client=_cid(client)
                )
            return
        self.trainers.send(self.state.mode, TrainerCommand.CHANGE, change=change, target=target, client=_cid(client))

    def _editable_world(self) -> LiveWorld:
        """The world the World tab's tools edit: the live world on screen (training, or a
        watched policy's); the arena's floors stay alike and a recording stays as it was."""
        world = self.stage.shown.world
        if world is None:
            raise UserError(
                "the World tab's tools edit the live world: the arena's floors stay alike and a "
                "replay shows a recording as it was"
            )
        return world


class ExportController(Controller):
    """The Export tab's run summary (its video: record_actions.py)."""

    def __init__(self, ctx: Context) -> None:
        super().__init__(ctx)
        self.history = ctx.history
        self.panels = ctx.panels
        self.download = ctx.download
        self.submit = ctx.submit
        self.last_export: Path | None = None  # folder of the latest export (tests wait for it)

    def export(self, client) -> None:
        self._need_training()
        info = self.trainers.info[self.state.mode]
        if not info.run_path:
            raise UserError("the trainer of this mode has not started its run yet; try again in a moment")
        snap = self.live.snapshot()
        args = dict(
            run_name=info.run,
            run_path=Path(info.run_path),
            history=self.history,
            settings=self.state.plain(),
            selected=self.state.mode,
            live={"robots": len(snap["robots"]), "packages": len(snap["packages"]), "trash": len(snap["trash"])},
            runs_by_mode={m: self.trainers.info[m].run for m in MODES},
        )
        # Matplotlib takes a second or so: off the loop thread, so the scene keeps moving.
        threading.Thread(target=self._write_export, args=(client, args), daemon=True).start()

    def _write_export(self, client, args: dict) -> None:
        """The export thread: writes and sends the files, and hands the result back to
        the loop (EXPORTED), which alone changes the state and tells the browser."""
        try:
            folder, data = export_mod.export_summary(**args)
        except Exception as exc:  # noqa: BLE001
            self.submit(Cmd.EXPORTED, client, error=str(exc))
            return
        self.download(client, f"{args['run_name']}_summary.zip", data)
        self.submit(Cmd.EXPORTED, client, folder=str(folder))

    def show_export(self, client, folder: str | None = None, error: str | None = None) -> None:
        """The export thread's result, shown by the loop thread (the one thread that
        changes the state and the controls)."""
        if error is not None:
            self.notify(client, f"export failed: {error}", error=True)
            return
        assert folder is not None
        self.last_export = Path(folder)
        self.panels.export_info.content = f"Last export: `{folder}`"
        self.notify(client, f"Wrote {len(export_mod.FILES)} files to {folder}", title="Exported")


def floor_point(origin, direction) -> np.ndarray:
    """Where a click's ray meets the floor plane z = 0: o + (-o_z / d_z) d."""
    o = np.asarray(origin, np.float64)
    d = np.asarray(direction, np.float64)
    if d[2] >= -1e-9:
        raise UserError("that click does not point at the floor (turn the camera towards the floor)")
    return (o + (-o[2] / d[2]) * d)[:2]


def _cid(client) -> int | None:
    return None if client is None else client.client_id
