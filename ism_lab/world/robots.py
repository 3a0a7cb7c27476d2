"""Every robot's state in one place: arrays over (world E, robot N, ...).

Each field says its dtype, the shape after (E, N) and the value a robot starts with
(a new robot, or every robot of a world at a new episode); `grow`, `drop` and `reset`
loop over the fields, so a new per-robot value is one line here and nothing else.
"""

from __future__ import annotations

from dataclasses import InitVar, dataclass, field, fields

import numpy as np

from ism_lab.config import MAX_TEAM
from ism_lab.errors import UserError

EPISODE_STATS = ("reward", "length", "packages", "trash_cleaned", "robots_shot", "trash_touched")


def check_team_size(n: int) -> int:
    if not 1 <= n <= MAX_TEAM:
        raise UserError(f"team size must be between 1 and {MAX_TEAM} robots (got {n})")
    return n


def _per_robot(dtype, tail: tuple = (), start=0):
    return field(init=False, repr=False, metadata={"dtype": dtype, "tail": tail, "start": start})


@dataclass(eq=False)
class RobotState:
    n_envs: InitVar[int]
    n_robots: InitVar[int]
    pos: np.ndarray = _per_robot(np.float64, (2,))  # in its own world's frame
    angle: np.ndarray = _per_robot(np.float64)  # heading, radians in [-pi, pi)
    vel: np.ndarray = _per_robot(np.float64, (2,))  # what the next physics step starts from
    frozen_left: np.ndarray = _per_robot(np.int64)  # decisions until it may act again
    laser_on: np.ndarray = _per_robot(np.bool_, start=False)
    laser_length: np.ndarray = _per_robot(np.float64)  # how far the beam went; 0 while off
    # sums over the running episode, one column per EPISODE_STATS entry
    episode: np.ndarray = _per_robot(np.float64, (len(EPISODE_STATS),))

    def __post_init__(self, n_envs: int, n_robots: int) -> None:
        for f in fields(self):
            m = f.metadata
            setattr(self, f.name, np.full((n_envs, n_robots) + m["tail"], m["start"], dtype=m["dtype"]))

    @property
    def n_robots(self) -> int:
        return self.pos.shape[1]

    @property
    def stats(self) -> dict[str, np.ndarray]:
        """EPISODE_STATS name -> (E, N) view of its column (adding to a view adds to the state)."""
        return {name: self.episode[..., k] for k, name in enumerate(EPISODE_STATS)}

    def grow(self) -> int:
        """One more robot at the end of every world, with every field at its start value.
        Returns its index."""
        for f in fields(self):
            a, m = getattr(self, f.name), f.metadata
            new = np.full((a.shape[0], 1) + m["tail"], m["start"], dtype=m["dtype"])
            setattr(self, f.name, np.concatenate([a, new], axis=1))
        return self.n_robots - 1  # type: ignore[attr-defined]  # the property below; mypy sees the InitVar

    def drop(self, index: int) -> None:
        """Robot `index` leaves every world; the ones after it move down one place."""
        for f in fields(self):
            setattr(self, f.name, np.delete(getattr(self, f.name), index, axis=1))

    def reset(self, worlds: np.ndarray) -> None:
        """Every robot of the chosen worlds (a mask or indices over E) back to start values."""
        for f in fields(self):
            getattr(self, f.name)[worlds] = f.metadata["start"]
