"""Scripted policies. Each maps a batch of observations (E, N, obs_dim) to actions
(E, N, 4), reading only what a robot observes, so they run in every mode.

* random: uniform over each action branch.
* greedy: head for the nearest observed package; fire when a trash is in the beam's
  path and no robot is in front of it; never fire at robots; turn away from walls and
  trash just ahead; wander when nothing is in sight.
"""

from __future__ import annotations

import numpy as np

from ism_lab.env.batch import ACTION_NVEC
from ism_lab.errors import UserError
from ism_lab.ism.sensing import CHANNELS

# action branch values (see world/batch_world.py)
NONE, FORWARD, RIGHT, LEFT = 0, 1, 1, 2
ROT_RIGHT, ROT_LEFT = 1, 2


class RandomPolicy:
    name = "random"

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        E, N = obs.shape[:2]
        return self.rng.integers(0, ACTION_NVEC, size=(E, N, len(ACTION_NVEC)))


class GreedyPolicy:
    name = "greedy"

    def __init__(self, cells: int = 10, cell: float = 2.0, seed: int = 0):
        self.C, self.cell = cells, cell
        self.rng = np.random.default_rng(seed)
        centres = -cells * cell / 2 + (np.arange(cells) + 0.5) * cell
        gx, gy = np.meshgrid(centres, centres, indexing="ij")
        self.x, self.y = gx.ravel(), gy.ravel()  # cell centres, robot frame
        self.dist = np.hypot(self.x, self.y)
        self.angle = np.arctan2(self.y, self.x)
        self.in_beam = (np.abs(self.y) < 1.75) & (self.x > 0)  # cells the laser sweeps
        self.ahead = (np.abs(self.y) < 2.0) & (self.x > 0) & (self.x < 4.0)
        self._wander: np.ndarray | None = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        E, N, _ = obs.shape
        CC = self.C * self.C
        grid = obs[..., : len(CHANNELS) * CC].reshape(E, N, len(CHANNELS), CC)
        robots, packages, trash, walls = grid[:, :, 0], grid[:, :, 2], grid[:, :, 3], grid[:, :, 4]
        act = np.zeros((E, N, 4), dtype=np.int64)

        # Target: the nearest observed package.
        d = np.where(packages > 0, self.dist, np.inf)
        target = d.argmin(axis=-1)
        has_target = np.isfinite(d.min(axis=-1))
        bearing = self.angle[target]
        act[..., 2] = np.where(
            has_target & (bearing > 0.3), ROT_LEFT, np.where(has_target & (bearing < -0.3), ROT_RIGHT, NONE)
        )
        act[..., 0] = np.where(has_target & (np.abs(bearing) < 1.2), FORWARD, NONE)

        # Fire at a trash in the beam's path unless a robot stands nearer on that path.
        t_d = np.where((trash > 0) & self.in_beam, self.dist, np.inf).min(axis=-1)
        r_d = np.where((robots > 0) & self.in_beam, self.dist, np.inf).min(axis=-1)
        act[..., 3] = (np.isfinite(t_d) & (t_d < r_d)).astype(np.int64)

        # Wander when nothing is in sight: forward, with a turn now and then.
        if self._wander is None or self._wander.shape != (E, N):
            self._wander = self.rng.integers(0, 3, size=(E, N))
        flip = self.rng.random((E, N)) < 0.05
        self._wander[flip] = self.rng.integers(0, 3, size=int(flip.sum()))
        idle = ~has_target
        act[..., 0][idle] = FORWARD
        act[..., 2][idle] = self._wander[idle]

        # A wall or a trash right ahead: turn instead of driving into it.
        blocked = ((walls > 0) & self.ahead).any(axis=-1) | ((trash > 0) & self.ahead).any(axis=-1) & ~act[
            ..., 3
        ].astype(bool)
        act[..., 0][blocked] = NONE
        act[..., 2][blocked & (act[..., 2] == NONE)] = ROT_LEFT
        return act


def make_scripted(name: str, seed: int = 0, cells: int = 10, cell: float = 2.0):
    if name == "random":
        return RandomPolicy(seed)
    if name == "greedy":
        return GreedyPolicy(cells, cell, seed)
    raise UserError(f"unknown scripted policy {name!r}; use 'random' or 'greedy'")
