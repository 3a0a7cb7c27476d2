"""Packages and trash: positions in numpy, never pymunk bodies.

Each kind has slots (E, K). A slot is `alive` while the item exists in the world's
count; an alive item is `active` (on the floor) unless it waits to reappear
(`timer` > 0). Collected or cleaned items respawn at a new random free position after
`respawn_delay`; removed items (the dashboard's tool) free their slot.
"""

from __future__ import annotations

import numpy as np


class ItemSlots:
    def __init__(self, n_envs: int, count: int):
        self.pos = np.zeros((n_envs, count, 2))
        self.alive = np.ones((n_envs, count), dtype=bool)
        self.timer = np.zeros((n_envs, count))

    @property
    def active(self) -> np.ndarray:
        return self.alive & (self.timer <= 0)

    def grow(self, extra: int) -> None:
        E = self.pos.shape[0]
        self.pos = np.concatenate([self.pos, np.zeros((E, extra, 2))], axis=1)
        self.alive = np.concatenate([self.alive, np.zeros((E, extra), dtype=bool)], axis=1)
        self.timer = np.concatenate([self.timer, np.zeros((E, extra))], axis=1)

    def free_slot(self, e: int) -> int:
        """Index of an unused slot in world e, growing every world's slots if needed."""
        empty = np.flatnonzero(~self.alive[e])
        if len(empty):
            return int(empty[0])
        self.grow(max(4, self.pos.shape[1] // 4))
        return int(np.flatnonzero(~self.alive[e])[0])


def sample_free(rng: np.random.Generator, cells: np.ndarray, cell_size: float, n: int) -> np.ndarray:
    """n uniform random free points (n, 2): a random free raster cell, jittered within it."""
    idx = rng.integers(0, len(cells), size=n)
    return cells[idx] + rng.uniform(-cell_size / 2, cell_size / 2, size=(n, 2))
