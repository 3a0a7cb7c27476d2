"""The Information Sharing Matrix (paper Sec. III-B; SPEC section 6).

Layers of d x d counts: robots, packages, trash (add a layer by adding a name to
`LAYER_NAMES` and its points to the dict passed to `count_layers`).

* `ism_cell`   — paper Eq. 2, the cell of an object.
* `ism_global` — ISM-Global: every object in the world is counted.
* `ism_shared` — ISM-Shared, paper Algorithm 1: every robot reports its own position and
  the items it observes; an item seen by several robots is counted once.
The environment calls the batched forms (`count_layers`, `shared_item_masks`), the same
code path as these public functions.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ism_lab.ism.sensing import observed_by

LAYER_NAMES = ("robots", "packages", "trash")


def ism_cell(coords: np.ndarray, floor: float = 100.0, grid: int = 10) -> np.ndarray:
    """Paper Eq. 2, per axis: floor((op + l/2) / (l/d)), clipped into [0, d-1] so that an
    object exactly on the far edge lands in the last cell."""
    cell = np.floor((np.asarray(coords, dtype=np.float64) + floor / 2) / (floor / grid)).astype(np.int64)
    return np.clip(cell, 0, grid - 1)


def count_layers(
    layers: Sequence[tuple[np.ndarray, np.ndarray | None]], n_envs: int, floor: float = 100.0, grid: int = 10
) -> np.ndarray:
    """Count points per cell for each layer, for a batch of worlds.
    layers: [(points (E, K, 2), mask (E, K) or None), ...] -> (E, L, grid, grid) float32.
    Row = x cell, column = y cell."""
    L = len(layers)
    per_world = L * grid * grid
    ids = []
    for layer, (pts, mask) in enumerate(layers):
        if pts.shape[1] == 0:
            continue
        cell = ism_cell(pts, floor, grid)
        flat = np.arange(n_envs)[:, None] * per_world + layer * grid * grid + cell[..., 0] * grid + cell[..., 1]
        ids.append(flat[mask] if mask is not None else flat.ravel())
    counts = np.bincount(np.concatenate(ids) if ids else np.zeros(0, np.int64), minlength=n_envs * per_world)
    return counts.reshape(n_envs, L, grid, grid).astype(np.float32)


def shared_item_masks(seen: np.ndarray) -> np.ndarray:
    """Algorithm 1, lines 6-12: an item enters ISM-Shared if at least one robot observes
    it, and only once however many do. seen (E, N, K) -> (E, K)."""
    return np.asarray(seen.any(axis=1))


def _as_points(a) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    return a.reshape(1, -1, 2)


def ism_global(robots, packages, trash, *, floor: float = 100.0, grid: int = 10) -> np.ndarray:
    """ISM-Global: counts of every robot, package and trash. Arrays (k, 2) -> (3, grid, grid)."""
    layers = [(_as_points(robots), None), (_as_points(packages), None), (_as_points(trash), None)]
    return count_layers(layers, 1, floor, grid)[0]


def ism_shared(
    robots, headings, packages, trash, *, floor: float = 100.0, grid: int = 10, sensing: float = 20.0, walls=None
) -> np.ndarray:
    """ISM-Shared (Algorithm 1): all robots (each reports its own position), and the
    packages and trash inside at least one robot's sensing square, each counted once.
    `walls` (W, 2, 2): with occlusion, an item behind a wall from a robot is not its to report."""
    r = _as_points(robots)
    h = np.asarray(headings, dtype=np.float64).reshape(1, -1)
    p, t = _as_points(packages), _as_points(trash)
    seen_p = shared_item_masks(observed_by(r, h, p, sensing, walls=walls))
    seen_t = shared_item_masks(observed_by(r, h, t, sensing, walls=walls))
    return count_layers([(r, None), (p, seen_p), (t, seen_t)], 1, floor, grid)[0]
