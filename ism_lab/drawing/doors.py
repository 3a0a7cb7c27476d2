"""A changing layout's doors as every painter draws them (the pictures of `frames.py`
and the dashboard's 3D scene): a closed door in its own colour instead of the wall's,
an open one as a faint line along its segment.

A state (a snapshot, a recording's frame) names its doors in `doors` (D, 2, 2) and
`doors_closed` (D,) bool. A closed door's segment is also among the state's `walls`,
because it stands (the physics and the sensors see it), so a painter draws the walls
without it and the door apart. A state without `doors` (an old recording, a layout with
none) has no doors: its walls are drawn as they are.
"""

from __future__ import annotations

import numpy as np

NO_DOORS = np.zeros((0, 2, 2))
NO_DOORS.flags.writeable = False


def doors_of(state: dict) -> tuple[np.ndarray, np.ndarray]:
    """(doors (D, 2, 2) float64, closed (D,) bool) of a state; none where it names none."""
    doors = state.get("doors")
    if doors is None or len(doors) == 0:
        return NO_DOORS, np.zeros(0, bool)
    doors = np.asarray(doors, np.float64).reshape(-1, 2, 2)
    closed = np.asarray(state.get("doors_closed", np.zeros(len(doors), bool)), bool).reshape(-1)
    return doors, closed


def without_closed_doors(walls: np.ndarray, doors: np.ndarray, closed: np.ndarray) -> np.ndarray:
    """The walls (W, 2, 2) less the closed doors' segments among them (to draw as doors)."""
    walls = np.asarray(walls, np.float64).reshape(-1, 2, 2)
    shut = np.asarray(doors, np.float64).reshape(-1, 2, 2)[np.asarray(closed, bool)]
    if not len(shut) or not len(walls):
        return walls
    # the segments are the same rows of the layout's pieces; a tolerance for float32 copies
    same = np.abs(walls[:, None] - shut[None]).max(axis=(2, 3)) < 1e-4
    return walls[~same.any(axis=1)]


def dashes(a: np.ndarray, b: np.ndarray, dash: float) -> np.ndarray:
    """(M, 2, 2): a dashed line from a to b, dashes about `dash` long with gaps as long,
    one at each end (so a short door is one dash)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    length = float(np.hypot(*(b - a)))
    m = max(1, int(round((length / max(dash, 1e-9) + 1) / 2)))
    step = (b - a) / (2 * m - 1)
    starts = a + step * (2 * np.arange(m))[:, None]
    return np.stack([starts, starts + step], axis=1)
