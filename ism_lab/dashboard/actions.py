"""What the commands of the Train, World and Export tabs do: validate, apply to the
live world and the state, tell the trainers, record the change. Mixed into
`Dashboard`; every handler runs on the loop thread (see server.py), and raises
`UserError` for input that cannot be used, which the loop turns into a notification
in the browser that sent it.

A handler is `handler(self, client, **args)`; `command_table.py` says which command
each one applies.
"""

from __future__ import annotations

import math
import threading
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from ism_lab.config import MODES, CommConfig
from ism_lab.dashboard import export as export_mod
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.network import format_offline, offline_after_team
from ism_lab.dashboard.settings import GUI_MAX_TEAM
from ism_lab.dashboard.trainer_messages import TrainerCommand
from ism_lab.errors import UserError
from ism_lab.layouts import load_layout

if TYPE_CHECKING:
    import viser

    from ism_lab.config import ExperimentConfig
    from ism_lab.dashboard.history import History
    from ism_lab.dashboard.live_world import LiveWorld
    from ism_lab.dashboard.panels import Panels
    from ism_lab.dashboard.scene import Geometry
    from ism_lab.dashboard.state import LiveState
    from ism_lab.dashboard.trainers import TrainerPool


class Actions:
    """Its public methods are exactly the handlers of these tabs' commands (a test
    checks that each is in the command table). Other threads never call them: they
    `submit` a command, and the loop calls the handler."""

    # What the handlers use, all set by `Dashboard.__init__` (server.py):
    exp: ExperimentConfig  # the experiment the dashboard started from (the floor)
    state: LiveState  # what the user set
    live: LiveWorld  # the world on screen
    trainers: TrainerPool  # each mode's trainer process
    history: History  # each mode's metrics, for the plots and the export
    geom: Geometry  # the floor's size, for clicks
    panels: Panels  # the controls (the export's line)
    server: viser.ViserServer  # the browsers, for the export's download
    checkpoint_paths: dict[str, dict[str, str]]  # per mode: the list's label -> checkpoint file
    last_click: tuple[float, float] | None  # floor point of the latest click
    last_export: Path | None  # folder of the latest export
    # ...and methods: the Dashboard's, then the Network tab's (network.py)
    submit: Callable[..., None]
    notify: Callable[..., None]
    mode_experiment: Callable[[str], ExperimentConfig]
    _show_checkpoints: Callable[[], None]
    _toggle_offline: Callable[..., None]
    _follow_live_comm: Callable[..., None]
    # ...and the Runs tab's (watch_actions.py): with --watch nothing trains until asked
    _start_training: Callable[..., None]

    def _apply_trainers(self) -> None:
        """Start, pause and resume trainers to match the state, once training was started."""
        if self.state.theatre.training_started:
            self.trainers.apply(self.state.mode, self.state.paused, self.state.train_all)

    def _need_training(self) -> None:
        if not self.state.theatre.training_started:
            raise UserError("nothing is training yet: press Start training (Train tab) first")

    def set_mode(self, client, value) -> None:
        if value not in MODES:
            raise UserError(f"unknown mode {value!r}; use one of {', '.join(MODES)}")
        if value == self.state.mode:
            return
        self.mode_experiment(value)  # refuses an experiment this mode cannot run, before anything changes
        previous = self.state.mode
        self.state.mode = value
        self.live.set_mode(value)
        self._apply_trainers()
        self.trainers.record_event(MODES, kind="mode", shown=value, previous=previous)
        self._show_checkpoints()

    def set_team_size(self, client, value) -> None:
        try:
            n = float(value)
        except (TypeError, ValueError):
            raise UserError(f"team size must be a whole number from 1 to {GUI_MAX_TEAM}, got {value!r}") from None
        if not math.isfinite(n) or n != int(n) or not 1 <= n <= GUI_MAX_TEAM:
            raise UserError(f"team size must be a whole number from 1 to {GUI_MAX_TEAM}, got {value!r}")
        n = int(n)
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
            self.notify(client, f"robot{'s' if len(left) > 1 else ''} {format_offline(left)} left the team, so "
                                f"{'they are' if len(left) > 1 else 'it is'} no longer marked offline"
                                + (f" (still offline: {format_offline(comm.offline)})" if comm.offline else ""))
        else:
            self.trainers.broadcast(TrainerCommand.CONFIGURE, team_size=n)
            self.trainers.record_event(MODES, kind="team_size", value=n)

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
        try:
            s = float(value)
        except (TypeError, ValueError):
            raise UserError(f"seed must be a whole number >= 0, got {value!r}") from None
        if not math.isfinite(s) or s != int(s) or s < 0 or s >= 2**31:
            raise UserError(f"seed must be a whole number from 0 to 2^31-1, got {value!r}")
        self.state.seed = int(s)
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
        full = self.checkpoint_paths[self.state.mode].get(label, label)
        if not full or not Path(full).is_file():
            raise UserError("no checkpoint selected: save one first, then pick it in the list")
        self._need_training()
        self.trainers.send(self.state.mode, TrainerCommand.LOAD, path=full, client=_cid(client))

    def set_tool(self, client, value) -> None:
        if value not in ("package", "trash", "robot", "remove", "offline"):
            raise UserError(f"unknown tool {value!r}")
        self.state.tool = value

    def set_overlay(self, client, value) -> None:
        self.state.overlay = value if value in ("global", "shared") else None

    def set_overlay_layer(self, client, value) -> None:
        if value not in ("robots", "packages", "trash"):
            raise UserError(f"unknown ISM layer {value!r}")
        self.state.overlay_layer = value

    def click(self, client, origin, direction, tool: str | None = None) -> None:
        xy = floor_point(origin, direction)
        self.last_click = (float(xy[0]), float(xy[1]))
        tool = tool or self.state.tool
        world = self._editable_world()  # first: the arena's floors lie beyond the live floor's edges
        h = self.geom.floor / 2
        if abs(xy[0]) > h or abs(xy[1]) > h:
            raise UserError(f"click at ({xy[0]:.1f}, {xy[1]:.1f}) is outside the floor [-{h:g}, {h:g}]^2")
        training = world is self.live  # only the training world's edits are the runs' events
        if tool == "offline":
            if not training:
                raise UserError("the offline tool sets the training network (Network tab); a watched policy "
                                "plays on its own network: go back to training to use it")
            self._toggle_offline(client, xy)
            return
        if tool == "remove":
            removed = world.remove_nearest(xy)
            if removed is None:
                raise UserError("nothing to remove")
            if training:
                self.trainers.record_event([self.state.mode], kind="remove", object=removed[0],
                                           x=round(xy[0], 2), y=round(xy[1], 2))
                if removed[0] == "robot":
                    self._follow_live_comm(reason=f"robot {removed[1]} removed")
            return
        if tool == "robot" and world.n_robots >= GUI_MAX_TEAM:
            raise UserError(f"the live world already has {GUI_MAX_TEAM} robots (the most the dashboard runs)")
        world.place(tool, xy)
        if training:
            self.trainers.record_event([self.state.mode], kind="place", object=tool, x=round(xy[0], 2),
                                       y=round(xy[1], 2))

    def respawn_items(self, client) -> None:
        world = self._editable_world()
        world.respawn_items()
        if world is self.live:
            self.trainers.record_event([self.state.mode], kind="respawn_items")

    def _editable_world(self) -> LiveWorld:
        """The world the World tab's tools edit: the live world on screen (training, or a
        watched policy's); the arena's floors stay alike and a recording stays as it was."""
        world = self.stage.shown.world
        if world is None:
            raise UserError("the World tab's tools edit the live world: the arena's floors stay alike and a "
                            "replay shows a recording as it was")
        return world

    def export(self, client) -> None:
        self._need_training()
        info = self.trainers.info[self.state.mode]
        if not info.run_path:
            raise UserError("the trainer of this mode has not started its run yet; try again in a moment")
        snap = self.live.snapshot()
        args = dict(run_name=info.run, run_path=Path(info.run_path), history=self.history,
                    settings={k: v for k, v in asdict(self.state).items()}, selected=self.state.mode,
                    live={"robots": len(snap["robots"]), "packages": len(snap["packages"]),
                          "trash": len(snap["trash"])},
                    runs_by_mode={m: self.trainers.info[m].run for m in MODES})
        # Matplotlib takes a second or so: off the loop thread, so the scene keeps moving.
        threading.Thread(target=self._write_export, args=(client, args), daemon=True).start()

    def _write_export(self, client, args: dict) -> None:
        try:
            folder, data = export_mod.export_summary(**args)
        except Exception as exc:  # noqa: BLE001
            self.notify(client, f"export failed: {exc}", error=True)
            return
        self.last_export = folder
        self.submit(Cmd.EXPORTED, None, folder=str(folder))
        name = f"{args['run_name']}_summary.zip"
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for c in targets:
            try:
                c.send_file_download(name, data, save_immediately=True)
            except Exception:  # noqa: BLE001 - the browser left meanwhile
                pass
        self.notify(client, f"Wrote {len(export_mod.FILES)} files to {folder}", title="Exported")

    def show_export(self, client, folder: str) -> None:
        """The export thread's folder, written into the Export tab by the loop thread
        (the one thread that changes the controls)."""
        self.panels.export_info.content = f"Last export: `{folder}`"


def floor_point(origin, direction) -> np.ndarray:
    """Where a click's ray meets the floor plane z = 0: o + (-o_z / d_z) d."""
    o = np.asarray(origin, np.float64)
    d = np.asarray(direction, np.float64)
    if d[2] >= -1e-9:
        raise UserError("that click does not point at the floor (turn the camera towards the floor)")
    return (o + (-o[2] / d[2]) * d)[:2]


def _cid(client) -> int | None:
    return None if client is None else client.client_id
