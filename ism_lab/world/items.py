"""Packages and trash: positions in numpy, never pymunk bodies.

Each kind has slots (E, K). A slot is `alive` while the item exists in the world's
count; an alive item is `active` (on the floor) unless it waits to reappear
(`timer` > 0). Collected or cleaned items respawn at a new random free position after
`respawn_delay`; removed items (the dashboard's tool) free their slot.

Where the new position comes from: the world's generator, in slot order (training and
evaluation), or, for worlds built with a `respawn_seed` (the arena, where several
policies play the same world side by side), a stream of each slot's own: the k-th
respawn of slot s in world e is drawn from the seed (respawn_seed, kind, e, s, k), so it
lands at the same place on every floor whenever each floor's robots collect the item.
"""

from __future__ import annotations

import numpy as np


class ItemSlots:
    def __init__(self, n_envs: int, count: int, kind: int = 0):
        self.kind = kind  # 0 packages, 1 trash: part of a slot's own respawn stream
        self.pos = np.zeros((n_envs, count, 2))
        self.alive = np.ones((n_envs, count), dtype=bool)
        self.timer = np.zeros((n_envs, count))
        self.respawns = np.zeros((n_envs, count), dtype=np.int64)  # how often each slot has respawned

    @property
    def active(self) -> np.ndarray:
        return self.alive & (self.timer <= 0)

    def grow(self, extra: int) -> None:
        E = self.pos.shape[0]
        self.pos = np.concatenate([self.pos, np.zeros((E, extra, 2))], axis=1)
        self.alive = np.concatenate([self.alive, np.zeros((E, extra), dtype=bool)], axis=1)
        self.timer = np.concatenate([self.timer, np.zeros((E, extra))], axis=1)
        self.respawns = np.concatenate([self.respawns, np.zeros((E, extra), dtype=np.int64)], axis=1)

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


def slot_stream_points(seed: int, slots: ItemSlots, due: np.ndarray, cells: np.ndarray, cell_size: float) -> np.ndarray:
    """New points (n, 2) for the slots `due` (E, K), in the order of np.nonzero(due): each
    from the slot's own stream (its respawn count goes up by one)."""
    out = np.empty((int(due.sum()), 2))
    for j, (e, s) in enumerate(zip(*np.nonzero(due))):
        k = int(slots.respawns[e, s])
        slots.respawns[e, s] = k + 1
        rng = np.random.default_rng([seed, slots.kind, int(e), int(s), k])
        out[j] = sample_free(rng, cells, cell_size, 1)[0]
    return out
