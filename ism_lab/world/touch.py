"""Which items a robot touches during one decision, tested over the whole path.

A robot at top speed moves about 3.3 units per decision, more than an item's reach, so
testing only where it ends would let it drive through packages (SPEC section 3). The
robot's square is swept along each physics step of the decision (at the heading it had
when the step began) and tested once more where it ends: an item counts when its circle
meets the square at any moment.

In the robot's frame (square [-h, h]^2) an item at A moves along the segment from A to
A - D while the robot moves by D. The distance from a segment to a square is zero if
they cross (slab test); otherwise it is reached at an end of the segment or at a corner
of the square.
"""

from __future__ import annotations

import numpy as np

_CORNERS = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])


def segment_square_distance(A: np.ndarray, D: np.ndarray, h: float) -> np.ndarray:
    """Distance from the segment A -> A - D (..., 2) to the square [-h, h]^2 (...)."""
    ax, ay, dx, dy = A[..., 0], A[..., 1], D[..., 0], D[..., 1]
    # crossing: the parameter ranges where each coordinate lies in [-h, h] overlap in [0, 1]
    lo, hi = np.zeros(ax.shape), np.ones(ax.shape)
    for a, d in ((ax, dx), (ay, dy)):
        moving = np.abs(d) > 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (a - h) / d, (a + h) / d
        lo = np.where(moving, np.maximum(lo, np.minimum(t1, t2)), np.where(np.abs(a) <= h, lo, 2.0))
        hi = np.where(moving, np.minimum(hi, np.maximum(t1, t2)), hi)
    # otherwise: an end of the segment against the square, or a corner against the segment
    ex, ey = np.stack([ax, ax - dx]), np.stack([ay, ay - dy])
    qx, qy = ex - np.clip(ex, -h, h), ey - np.clip(ey, -h, h)
    best = (qx * qx + qy * qy).min(axis=0)
    kx = (_CORNERS[:, 0] * h).reshape((4,) + (1,) * ax.ndim)
    ky = (_CORNERS[:, 1] * h).reshape((4,) + (1,) * ax.ndim)
    len2 = np.maximum(dx * dx + dy * dy, 1e-12)
    t = np.clip(-((kx - ax) * dx + (ky - ay) * dy) / len2, 0.0, 1.0)  # along A -> A - D
    qx, qy = ax - t * dx - kx, ay - t * dy - ky
    best = np.minimum(best, (qx * qx + qy * qy).min(axis=0))
    return np.where(lo <= hi, 0.0, np.sqrt(best))


def swept_contacts(
    path: np.ndarray, headings: np.ndarray, items: np.ndarray, active: np.ndarray, half: float, radius: float
):
    """Every (world e, robot n, item k) whose item circle the robot's square met during
    the decision. path (S+1, E, N, 2): the robot's centre when each physics step began
    and where it ended; headings (S+1, E, N) likewise. Returns (e, n, k, key) with key =
    the step of first contact * 1000 + the centre distance then: the lower key touched first."""
    reach = half * np.sqrt(2.0) + radius
    lo, hi = path.min(axis=0), path.max(axis=0)  # (E, N, 2)
    x, y = items[:, None, :, 0], items[:, None, :, 1]
    near = (
        (x > lo[..., 0, None] - reach)
        & (x < hi[..., 0, None] + reach)
        & (y > lo[..., 1, None] - reach)
        & (y < hi[..., 1, None] + reach)
        & active[:, None, :]
    )
    e, n, k = np.nonzero(near)
    if len(e) == 0:
        return e, n, k, np.zeros(0)
    start = path[:, e, n]  # (S+1, C, 2)
    moved = np.concatenate([start[1:] - start[:-1], np.zeros((1,) + start.shape[1:])], axis=0)
    th = headings[:, e, n]
    c, s = np.cos(th), np.sin(th)
    rel = items[e, k][None] - start  # item - robot
    A = np.stack([rel[..., 0] * c + rel[..., 1] * s, -rel[..., 0] * s + rel[..., 1] * c], axis=-1)
    D = np.stack([moved[..., 0] * c + moved[..., 1] * s, -moved[..., 0] * s + moved[..., 1] * c], axis=-1)
    hit = segment_square_distance(A, D, half) < radius  # (S+1, C)
    touched = hit.any(axis=0)
    first = hit.argmax(axis=0)
    e, n, k, first = e[touched], n[touched], k[touched], first[touched]
    centre = np.sqrt((rel[first, np.flatnonzero(touched)] ** 2).sum(-1))
    return e, n, k, first * 1000.0 + centre
