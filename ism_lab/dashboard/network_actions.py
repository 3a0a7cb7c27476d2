"""The Network tab's controller: ISM-Shared's network (`comm`, parsed and checked in
network.py) and whether walls block the view (`world.sensing.occlusion`).

Each handler checks the whole new setting first (`comm_update` raises `UserError`
naming the bad value) and only then changes the live world, the state, every trainer
and events.jsonl, so a refusal leaves all of them as they were.
"""

from __future__ import annotations

import numpy as np

from ism_lab.config import MODES, CommConfig
from ism_lab.dashboard.context import Controller
from ism_lab.dashboard.network import COMM_FIELDS, comm_update
from ism_lab.dashboard.trainer_messages import TrainerCommand
from ism_lab.errors import UserError


class NetworkController(Controller):
    """The Network tab, and the World tab's offline tool (a click on a robot)."""

    def _comm(self) -> CommConfig:
        return CommConfig(**self.state.comm)

    def _apply_comm(self, new: CommConfig, **event) -> None:
        """Put a checked network into the live world, the state, every trainer and the
        run folders. The live world's `set_comm` validates again; it cannot refuse a
        setting `comm_update` let through, so nothing after it is left undone."""
        old = self.state.comm
        self.live.set_comm(new)
        self.state.comm = new.model_dump(mode="json")
        self.trainers.broadcast(TrainerCommand.CONFIGURE, comm=self.state.comm)
        changed = [k for k in COMM_FIELDS if old[k] != self.state.comm[k]]
        self.trainers.record_event(MODES, kind="comm", changed=changed, **self.state.comm, **event)

    def change_comm(self, client, **changes) -> None:
        new = comm_update(self._comm(), changes, self.state.team_size, self.live.n_robots)
        if new != self._comm():
            self._apply_comm(new)

    def perfect_network(self, client) -> None:
        if self._comm() != CommConfig():
            self._apply_comm(CommConfig())

    def set_occlusion(self, client, value) -> None:
        if not isinstance(value, (bool, np.bool_)):
            raise UserError(f"walls block the view: expected on or off (true or false), got {value!r}")
        on = bool(value)
        if on == self.state.occlusion:
            return
        self.live.set_occlusion(on)
        self.state.occlusion = on
        self.trainers.broadcast(TrainerCommand.CONFIGURE, occlusion=on)
        self.trainers.record_event(MODES, kind="occlusion", value=on)

    def _toggle_offline(self, client, xy) -> None:
        """The click tool: the robot nearest the click goes offline, or back online."""
        robots = self.live.snapshot()["robots"]
        dist = np.linalg.norm(robots - np.asarray(xy, float), axis=1)
        j = int(dist.argmin())
        if dist[j] > 2 * self.stage.geom.robot_size:
            raise UserError(
                f"no robot at ({xy[0]:.1f}, {xy[1]:.1f}): click on a robot to take it offline or bring it back"
            )
        now = set(self.state.comm["offline"])
        self.change_comm(client, offline=sorted(now ^ {j}))
        self.notify(client, f"robot {j} is {'offline' if j not in now else 'online again'}")

    def _follow_live_comm(self, reason: str) -> None:
        """A robot left the live world: its offline marks moved with the robots (see
        `BatchEnv.remove_robot`); the state and the trainers follow the live world."""
        live = self.live.env.comm.model_dump(mode="json")
        if live != self.state.comm:
            self._apply_comm(CommConfig(**live), reason=reason)
