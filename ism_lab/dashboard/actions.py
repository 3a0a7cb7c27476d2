"""What each GUI command does: validate, apply to the live world and the state,
tell the trainers, record the change. Mixed into `Dashboard`; every method runs on
the loop thread (see server.py), and raises `UserError` for input that cannot be
used, which the loop turns into a notification in the browser that sent it.

A handler is `_cmd_<name>(self, client, **args)` for the command `<name>`.
"""

from __future__ import annotations

import math
import threading
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ism_lab.config import MODES, CommConfig
from ism_lab.dashboard import export as export_mod
from ism_lab.dashboard.network import format_offline, offline_after_team
from ism_lab.dashboard.settings import MAX_TEAM
from ism_lab.dashboard.trainer_messages import TrainerCommand
from ism_lab.errors import UserError
from ism_lab.layouts import load_layout


class Actions:
    def _event(self, modes, **event) -> None:
        """Record a live change in the run folder(s) with each run's current step (a
        trainer not started yet has no run to record it in; it starts with the change)."""
        for mode in modes:
            proc = self.trainers.procs.get(mode)
            if proc is not None:
                proc.send(TrainerCommand.EVENT, **event)

    def _cmd_mode(self, client, value) -> None:
        if value not in MODES:
            raise UserError(f"unknown mode {value!r}; use one of {', '.join(MODES)}")
        if value == self.state.mode:
            return
        previous = self.state.mode
        self.state.mode = value
        self.live.set_mode(value)
        self.trainers.apply(self.state.mode, self.state.paused, self.state.train_all)
        self._event(MODES, kind="mode", shown=value, previous=previous)
        self._show_checkpoints()

    def _cmd_team_size(self, client, value) -> None:
        try:
            n = float(value)
        except (TypeError, ValueError):
            raise UserError(f"team size must be a whole number from 1 to {MAX_TEAM}, got {value!r}") from None
        if not math.isfinite(n) or n != int(n) or not 1 <= n <= MAX_TEAM:
            raise UserError(f"team size must be a whole number from 1 to {MAX_TEAM}, got {value!r}")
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
            self._event(MODES, kind="team_size", value=n, offline=comm.offline, offline_left=left)
            self.notify(client, f"robot{'s' if len(left) > 1 else ''} {format_offline(left)} left the team, so "
                                f"{'they are' if len(left) > 1 else 'it is'} no longer marked offline"
                                + (f" (still offline: {format_offline(comm.offline)})" if comm.offline else ""))
        else:
            self.trainers.broadcast(TrainerCommand.CONFIGURE, team_size=n)
            self._event(MODES, kind="team_size", value=n)

    def _cmd_layout(self, client, value) -> None:
        load_layout(value, floor=self.exp.world.floor)  # UserError for an unknown or broken one
        if value == self.state.layout:
            return
        self.live.set_layout(value)
        self.state.layout = value
        self.trainers.broadcast(TrainerCommand.CONFIGURE, layout=value)
        self._event(MODES, kind="layout", value=value)

    def _cmd_toggle_pause(self, client) -> None:
        self._cmd_pause(client, not self.state.paused)

    def _cmd_pause(self, client, value: bool = True) -> None:
        self.state.paused = bool(value)
        self.trainers.apply(self.state.mode, self.state.paused, self.state.train_all)
        self._event([self.state.mode], kind="pause" if self.state.paused else "resume")

    def _cmd_train_all(self, client, value) -> None:
        self.state.train_all = bool(value)
        self.trainers.apply(self.state.mode, self.state.paused, self.state.train_all)

    def _cmd_speed(self, client, value) -> None:
        v = float(value)
        if not 0 < v <= 64:
            raise UserError(f"watch speed must be between 0 and 64 times real time, got {value!r}")
        self.state.speed = v

    def _cmd_seed(self, client, value) -> None:
        try:
            s = float(value)
        except (TypeError, ValueError):
            raise UserError(f"seed must be a whole number >= 0, got {value!r}") from None
        if not math.isfinite(s) or s != int(s) or s < 0 or s >= 2**31:
            raise UserError(f"seed must be a whole number from 0 to 2^31-1, got {value!r}")
        self.state.seed = int(s)
        self.live.reset(self.state.seed)
        self._event([self.state.mode], kind="seed", value=self.state.seed)

    def _cmd_new_run(self, client) -> None:
        self.trainers.send(self.state.mode, TrainerCommand.NEW_RUN, seed=self.state.seed, client=_cid(client))
        self.history.replace(self.state.mode, [])

    def _cmd_save(self, client) -> None:
        self.trainers.send(self.state.mode, TrainerCommand.SAVE, client=_cid(client))

    def _cmd_select_checkpoint(self, client, value) -> None:
        self.state.checkpoint = value

    def _cmd_load(self, client, path: str | None = None) -> None:
        label = path or self.state.checkpoint
        full = self.checkpoint_paths[self.state.mode].get(label, label)
        if not full or not Path(full).is_file():
            raise UserError("no checkpoint selected: save one first, then pick it in the list")
        self.trainers.send(self.state.mode, TrainerCommand.LOAD, path=full, client=_cid(client))

    def _cmd_tool(self, client, value) -> None:
        if value not in ("package", "trash", "robot", "remove", "offline"):
            raise UserError(f"unknown tool {value!r}")
        self.state.tool = value

    def _cmd_overlay(self, client, value) -> None:
        self.state.overlay = value if value in ("global", "shared") else None

    def _cmd_overlay_layer(self, client, value) -> None:
        if value not in ("robots", "packages", "trash"):
            raise UserError(f"unknown ISM layer {value!r}")
        self.state.overlay_layer = value

    def _cmd_click(self, client, origin, direction, tool: str | None = None) -> None:
        xy = floor_point(origin, direction)
        self.last_click = (float(xy[0]), float(xy[1]))
        tool = tool or self.state.tool
        h = self.geom.floor / 2
        if abs(xy[0]) > h or abs(xy[1]) > h:
            raise UserError(f"click at ({xy[0]:.1f}, {xy[1]:.1f}) is outside the floor [-{h:g}, {h:g}]^2")
        if tool == "offline":
            self._toggle_offline(client, xy)
            return
        if tool == "remove":
            removed = self.live.remove_nearest(xy)
            if removed is None:
                raise UserError("nothing to remove")
            self._event([self.state.mode], kind="remove", object=removed[0], x=round(xy[0], 2), y=round(xy[1], 2))
            if removed[0] == "robot":
                self._follow_live_comm(reason=f"robot {removed[1]} removed")
            return
        if tool == "robot" and self.live.n_robots >= MAX_TEAM:
            raise UserError(f"the live world already has {MAX_TEAM} robots (the most the dashboard runs)")
        self.live.place(tool, xy)
        self._event([self.state.mode], kind="place", object=tool, x=round(xy[0], 2), y=round(xy[1], 2))

    def _cmd_respawn(self, client) -> None:
        self.live.respawn_items()
        self._event([self.state.mode], kind="respawn_items")

    def _cmd_export(self, client) -> None:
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
        threading.Thread(target=self._export, args=(client, args), daemon=True).start()

    def _export(self, client, args: dict) -> None:
        try:
            folder, data = export_mod.export_summary(**args)
        except Exception as exc:  # noqa: BLE001
            self.notify(client, f"export failed: {exc}", error=True)
            return
        self.last_export = folder
        self.submit("_exported", None, folder=str(folder))
        name = f"{args['run_name']}_summary.zip"
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for c in targets:
            try:
                c.send_file_download(name, data, save_immediately=True)
            except Exception:  # noqa: BLE001 - the browser left meanwhile
                pass
        self.notify(client, f"Wrote {len(export_mod.FILES)} files to {folder}", title="Exported")

    def _cmd__exported(self, client, folder: str) -> None:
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
