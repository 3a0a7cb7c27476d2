"""Small unit meshes (vertices, faces) that the scene instances many times. Each is
built once; size, place and turn come from the per-instance transforms."""

from __future__ import annotations

import numpy as np


def unit_box() -> tuple[np.ndarray, np.ndarray]:
    """A cube of side 1 centred on the origin; per-axis scales make walls and beams."""
    v = np.array([[x, y, z] for z in (-0.5, 0.5) for y in (-0.5, 0.5) for x in (-0.5, 0.5)], np.float32)
    # vertex index = x + 2y + 4z (each 0/1); faces wound outward
    f = np.array(
        [
            [0, 2, 1],
            [1, 2, 3],  # bottom (z-)
            [4, 5, 6],
            [5, 7, 6],  # top (z+)
            [0, 1, 4],
            [1, 5, 4],  # y-
            [2, 6, 3],
            [3, 6, 7],  # y+
            [0, 4, 2],
            [2, 4, 6],  # x-
            [1, 3, 5],
            [3, 7, 5],  # x+
        ],
        np.uint32,
    )
    return v, f


def cylinder(segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Radius 1, height 1, axis z, centred on the origin."""
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    bottom = np.column_stack([ring, np.full(segments, -0.5)])
    top = np.column_stack([ring, np.full(segments, 0.5)])
    v = np.vstack([bottom, top, [[0, 0, -0.5], [0, 0, 0.5]]]).astype(np.float32)
    cb, ct = 2 * segments, 2 * segments + 1
    faces = []
    for i in range(segments):
        j = (i + 1) % segments
        faces += [[i, j, segments + i], [j, segments + j, segments + i]]  # side
        faces += [[cb, j, i], [ct, segments + i, segments + j]]  # caps
    return v, np.array(faces, np.uint32)


def octahedron_sphere() -> tuple[np.ndarray, np.ndarray]:
    """A once-subdivided octahedron of radius 1: reads as a ball from above, a few
    dozen triangles so hundreds of instances stay cheap."""
    v = [np.array(p, float) for p in ([1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1])]
    faces = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    cache: dict[tuple[int, int], int] = {}

    def mid(i: int, j: int) -> int:
        key = (min(i, j), max(i, j))
        if key not in cache:
            m = v[i] + v[j]
            v.append(m / np.linalg.norm(m))
            cache[key] = len(v) - 1
        return cache[key]

    out = []
    for a, b, c in faces:
        ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
        out += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
    return np.array(v, np.float32), np.array(out, np.uint32)


def square_frame(border: float) -> tuple[np.ndarray, np.ndarray]:
    """The outline of a unit square (side 1, centred, in the z=0 plane) as a flat ring
    of width `border` (in the same unit): a sensing area scaled to 20 x 20."""
    o, i = 0.5, 0.5 - border
    v = np.array(
        [[-o, -o, 0], [o, -o, 0], [o, o, 0], [-o, o, 0], [-i, -i, 0], [i, -i, 0], [i, i, 0], [-i, i, 0]], np.float32
    )
    f = []
    for k in range(4):
        n = (k + 1) % 4
        f += [[k, n, 4 + k], [n, 4 + n, 4 + k]]
    return v, np.array(f, np.uint32)


def flat_tile() -> tuple[np.ndarray, np.ndarray]:
    """A unit square in the z=0 plane facing up (one ISM cell on the floor)."""
    v = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]], np.float32)
    return v, np.array([[0, 1, 2], [0, 2, 3]], np.uint32)


def yaw_quaternions(angles: np.ndarray) -> np.ndarray:
    """wxyz quaternions of rotations by `angles` (radians) about +z: shape (N, 4)."""
    half = np.asarray(angles, dtype=np.float64).reshape(-1) / 2
    q = np.zeros((half.size, 4), np.float32)
    q[:, 0] = np.cos(half)
    q[:, 3] = np.sin(half)
    return q
