"""Layouts as data: YAML files in `static_configs/layouts/` (SPEC section 2).

A layout is named by a path to its file, or by its name (the file's stem), looked up in
`layout_folders()`: the layouts the package ships, then each folder of the environment
variable ISM_LAB_LAYOUTS (separated like PATH), then `static_configs/layouts/` of the
current folder. So a user adds a layout without touching the package; a name found in
two of these folders is refused (which file it meant would depend on where it ran).

A layout is validated when loaded: walls inside the floor, no zero-length or overlapping
walls, and every free region reachable from every other (a flood fill on a fine raster,
with the clearance a robot needs).

A layout may change with time (`changes:`: doors, moving walls, item density, switches to
another layout; `changes.py`). A `Layout` is then the layout as it stands at one clock:
`load_layout` gives it at clock 0, `layout.at(t)` at clock t (one object per distinct
state, shared, with its rasters cached), and reachability is checked with every door open
and every moving wall at home (a closed door may shut a room: that is what doors do).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ism_lab.files import STATIC_CONFIGS, format_validation_error, read_yaml, shipped_path
from ism_lab.errors import ConfigError
from ism_lab.layouts.changes import ChangesSpec, LayoutChanges, resolve

LAYOUT_DIR = STATIC_CONFIGS / "layouts"
LAYOUT_PATH_VAR = "ISM_LAB_LAYOUTS"
RASTER_RES = 0.25  # units per raster cell: fine enough for 1-unit walls and 2-unit robots
MAX_STATES = 16  # a changing layout's states kept with their rasters (a few MB each)
_NO_DOORS = np.zeros((0, 2, 2))
_NO_DOORS.flags.writeable = False


class LayoutFile(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    name: str
    thickness: float = Field(1.0, gt=0, le=10)
    walls: list[tuple[tuple[float, float], tuple[float, float]]] = []
    description: str = ""
    changes: ChangesSpec | None = None


@dataclass(frozen=True)
class Layout:
    name: str
    thickness: float
    floor: float
    interior: np.ndarray  # (W, 2, 2) interior wall segments (as they stand at this layout's clock)
    source: str = ""
    _cache: dict = field(default_factory=dict, compare=False, repr=False)
    changes: LayoutChanges | None = field(default=None, compare=False, repr=False)
    state: tuple = ()  # a changing layout's state: (each door closed, each moving wall moved)

    def at(self, t: int) -> Layout:
        """The layout's walls as they stand at clock t (decisions of the world): this
        object itself for a layout that never changes. A layout switched to is not
        followed here (`changes.switch_at`): the world does that."""
        if self.changes is None:
            return self
        state = self.changes.state_at(t)
        states = self.changes.states
        if state not in states:
            if len(states) >= MAX_STATES:  # many doors on unrelated periods: keep the recent
                del states[next(iter(states))]
            states[state] = replace(self, interior=self.changes.walls_at(state), state=state, _cache={})
        return states[state]

    @property
    def doors(self) -> np.ndarray:
        """(D, 2, 2): the segments of this layout's doors, open or closed (none for a
        layout without doors). A closed door's segment is also among `walls` (it stands,
        and the physics and the sensors see it); an open one is not. For the painters,
        which draw a door as a door."""
        if self.changes is None or not self.changes.doors:
            return _NO_DOORS
        return self.changes.door_pieces

    @property
    def doors_closed(self) -> np.ndarray:
        """(D,) bool: which of `doors` are closed at this layout's clock."""
        return np.array(self.state[0] if self.state else (False,) * len(self.doors), dtype=bool)

    @property
    def walls(self) -> np.ndarray:
        """All wall segments, the four outer walls first (W+4, 2, 2)."""
        h = self.floor / 2
        outer = np.array([[[-h, -h], [h, -h]], [[h, -h], [h, h]], [[h, h], [-h, h]], [[-h, h], [-h, -h]]])
        return np.concatenate([outer, self.interior.reshape(-1, 2, 2)], axis=0)

    def wall_distance_raster(self) -> tuple[np.ndarray, float, float]:
        """Distance from each raster cell centre to the nearest wall centre line, on a
        grid covering the floor plus a margin. Returns (dist [R, R], origin, res)."""
        if "dist" not in self._cache:
            margin = 10.0
            lo = -self.floor / 2 - margin
            n = int(round((self.floor + 2 * margin) / RASTER_RES))
            centres = lo + (np.arange(n) + 0.5) * RASTER_RES
            xs, ys = np.meshgrid(centres, centres, indexing="ij")
            # inside the floor the outer walls are h - |x| and h - |y| away (the same
            # figures, to the last bit, as the distance to their segments); the interior
            # walls one at a time, so that a large floor needs no (cells x walls) array
            h = self.floor / 2
            dist = np.minimum(h - np.abs(xs), h - np.abs(ys))
            lower_to_nearest_segment(dist, xs, ys, self.interior.reshape(-1, 2, 2))
            outside = (np.abs(xs) > h) | (np.abs(ys) > h)
            dist[outside] = 0.0  # beyond the outer walls counts as wall
            self._cache["dist"] = (dist, lo, RASTER_RES)
        return self._cache["dist"]

    def free_mask(self, clearance: float) -> tuple[np.ndarray, float, float]:
        """Raster cells whose centre is at least `clearance` from every wall surface."""
        key = ("free", round(clearance, 6))
        if key not in self._cache:
            dist, lo, res = self.wall_distance_raster()
            self._cache[key] = (dist >= clearance + self.thickness / 2, lo, res)
        return self._cache[key]

    def spawn_cells(self, clearance: float, half: float) -> np.ndarray:
        """Centres of free raster cells inside the spawn square [-half, half]^2 (K, 2),
        with room for a jitter of half a raster cell."""
        key = ("spawn", round(clearance, 6), round(half, 6))
        if key not in self._cache:
            free, lo, res = self.free_mask(clearance + res_half_diag())
            idx = np.argwhere(free)
            centres = lo + (idx + 0.5) * res
            inside = np.all(np.abs(centres) <= half - res / 2, axis=1)
            self._cache[key] = centres[inside]
        return self._cache[key]

    def is_free(self, points: np.ndarray, clearance: float) -> np.ndarray:
        """Exact check: each point (K, 2) is on the floor and `clearance` from walls."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        h = self.floor / 2
        on_floor = np.all(np.abs(points) <= h - self.thickness / 2 - clearance, axis=1)
        if len(self.interior) == 0:
            return on_floor
        d = lower_to_nearest_segment(
            np.full(len(points), np.inf), points[:, 0], points[:, 1], self.interior.reshape(-1, 2, 2)
        )
        return on_floor & (d >= clearance + self.thickness / 2)


def res_half_diag() -> float:
    return RASTER_RES * 0.7072


def lower_to_nearest_segment(dist: np.ndarray, xs: np.ndarray, ys: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """`dist` (the shape of xs and ys), lowered in place to each point's distance from the
    nearest segment (W, 2, 2), one segment at a time: no (points x segments) array."""
    for seg in segs:
        np.minimum(dist, _distance_to_segment(xs, ys, seg), out=dist)
    return dist


def _distance_to_segment(xs: np.ndarray, ys: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distance from each point (xs, ys: arrays of any shape) to one segment (2, 2)."""
    (ax, ay), (bx, by) = seg
    abx, aby = bx - ax, by - ay
    apx, apy = xs - ax, ys - ay
    denom = max(abx * abx + aby * aby, 1e-12)
    t = np.clip((apx * abx + apy * aby) / denom, 0.0, 1.0)
    dx, dy = xs - (ax + t * abx), ys - (ay + t * aby)
    return np.sqrt(dx * dx + dy * dy)


def layout_folders() -> list[Path]:
    """Where a layout name is looked up, in order (absolute, each folder once)."""
    extra = [Path(p).expanduser() for p in os.environ.get(LAYOUT_PATH_VAR, "").split(os.pathsep) if p]
    folders: list[Path] = []
    for folder in [LAYOUT_DIR, *extra, Path("static_configs") / "layouts"]:
        folder = folder.resolve()
        if folder not in folders:
            folders.append(folder)
    return folders


def _named_files() -> dict[str, list[Path]]:
    found: dict[str, list[Path]] = {}
    for folder in layout_folders():
        for path in sorted(folder.glob("*.yaml")):
            found.setdefault(path.stem, []).append(path)
    return found


def available_layouts() -> list[str]:
    return sorted(_named_files())


def _resolve(name_or_path: str | Path) -> Path:
    text = str(name_or_path)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or "/" in text:
        path = shipped_path(path)
        if not path.is_file():
            raise ConfigError(f"layout file not found: {path}")
        return path
    found = _named_files()
    if text not in found:
        raise ConfigError(
            f"unknown layout {text!r}; available: {', '.join(sorted(found))} "
            f"(or give a path to a layout .yaml file, or add a folder of layouts to "
            f"${LAYOUT_PATH_VAR})"
        )
    if len(found[text]) > 1:
        raise ConfigError(
            f"layout {text!r} is in more than one folder ({', '.join(map(str, found[text]))}); "
            "rename one file or give the layout by its path"
        )
    return found[text][0]


def load_layout(name_or_path: str | Path, floor: float = 100.0, robot_clearance: float = 1.0) -> Layout:
    path = _resolve(name_or_path)
    return _load_cached(str(path.resolve()), path.stat().st_mtime_ns, float(floor), float(robot_clearance))


@lru_cache(maxsize=32)
def _load_cached(path: str, _mtime: int, floor: float, robot_clearance: float) -> Layout:
    data = read_yaml(path)
    try:
        spec = LayoutFile.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, path)) from None
    walls = np.array(spec.walls, dtype=float).reshape(-1, 2, 2)
    layout = Layout(spec.name, spec.thickness, floor, walls, source=path)
    if spec.changes is None:
        validate_layout(layout, robot_clearance, source=path)
        return layout
    _check_walls(layout, path)
    changes = resolve(
        spec.changes,
        walls,
        spec.thickness,
        floor,
        path,
        load=lambda name: load_layout(_beside(name, path), floor, robot_clearance),
        overlap=_collinear_overlap,
    )
    all_open = ((False,) * len(changes.doors), (False,) * len(changes.movers))
    _check_reachable(replace(layout, interior=changes.walls_at(all_open), _cache={}), robot_clearance, path)
    return replace(layout, changes=changes, _cache={}).at(0)


def _beside(name: str, source: str) -> str:
    """A layout a file names: a relative path to a file is taken from that file's folder."""
    path = Path(name)
    if path.suffix in (".yaml", ".yml") and not path.is_absolute() and path.parts[:1] != ("static_configs",):
        return str(Path(source).parent / path)
    return name


def validate_layout(layout: Layout, robot_clearance: float = 1.0, source: str = "layout") -> None:
    _check_walls(layout, source)
    _check_reachable(layout, robot_clearance, source)


def _check_walls(layout: Layout, source: str) -> None:
    h = layout.floor / 2
    for i, seg in enumerate(layout.interior):
        (x1, y1), (x2, y2) = seg
        if np.any(np.abs(seg) > h + 1e-9):
            raise ConfigError(
                f"{source}: wall {i} [[{x1}, {y1}], [{x2}, {y2}]] lies outside the floor "
                f"(coordinates must be within [-{h:g}, {h:g}])"
            )
        if np.hypot(x2 - x1, y2 - y1) < 1e-6:
            raise ConfigError(f"{source}: wall {i} [[{x1}, {y1}], [{x2}, {y2}]] has zero length")
    for i in range(len(layout.interior)):
        for j in range(i + 1, len(layout.interior)):
            if _collinear_overlap(layout.interior[i], layout.interior[j]):
                raise ConfigError(f"{source}: walls {i} and {j} overlap (they lie on one line and share a stretch)")


def _collinear_overlap(s1: np.ndarray, s2: np.ndarray) -> bool:
    d1 = s1[1] - s1[0]
    length = np.linalg.norm(d1)
    u = d1 / length
    for p in s2:
        q = p - s1[0]
        if abs(u[0] * q[1] - u[1] * q[0]) > 1e-6:
            return False
    t = sorted([0.0, float(length)])
    t2 = sorted([float(np.dot(s2[0] - s1[0], u)), float(np.dot(s2[1] - s1[0], u))])
    return min(t[1], t2[1]) - max(t[0], t2[0]) > 1e-6


def _check_reachable(layout: Layout, robot_clearance: float, source: str) -> None:
    """Flood fill over the cells a robot's centre can occupy; all must be connected."""
    free, lo, res = layout.free_mask(robot_clearance)
    total = int(free.sum())
    if total == 0:
        raise ConfigError(f"{source}: the walls leave no free space for robots (thickness {layout.thickness:g})")
    labels = _label_components(free)
    sizes = np.bincount(labels[free])
    sizes = sizes[sizes > 0]
    if len(sizes) > 1:
        cut = total - sizes.max()
        idx = np.argwhere(free & (labels != np.argmax(np.bincount(labels[free]))))[0]
        where = lo + (idx + 0.5) * res
        raise ConfigError(
            f"{source}: the walls cut off an area a robot cannot reach "
            f"({len(sizes)} separate regions; e.g. around ({where[0]:.1f}, {where[1]:.1f}), "
            f"{cut * res * res:.0f} square units in all)"
        )


def _label_components(mask: np.ndarray) -> np.ndarray:
    """4-connected component labels of a raster: each True cell gets the flat index of
    its component's first cell, the rest 0. The runs of True cells in each row are joined
    to the runs they touch in the row before (union-find over runs), so the cost grows
    with the number of runs, not with the area or the length of a corridor."""
    rows, cols = mask.shape
    edges = np.diff(np.pad(mask, ((0, 0), (1, 1))).astype(np.int8), axis=1)
    run_row, run_start = np.nonzero(edges == 1)
    run_end = np.nonzero(edges == -1)[1]  # one past the run's last cell
    parent = list(range(len(run_row)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    row_first = np.searchsorted(run_row, np.arange(rows + 1))
    for r in range(1, rows):
        above, here = int(row_first[r - 1]), int(row_first[r])
        above_end, here_end = here, int(row_first[r + 1])
        while above < above_end and here < here_end:
            if run_start[above] < run_end[here] and run_start[here] < run_end[above]:
                a, b = root(above), root(here)
                parent[max(a, b)] = min(a, b)  # the earlier run leads: its first cell names the component
            if run_end[above] < run_end[here]:
                above += 1
            else:
                here += 1
    firsts = np.array([root(i) for i in range(len(parent))], dtype=np.int64)
    labels = np.zeros(mask.size, dtype=np.int64)
    starts = run_row * cols + run_start  # each run's first cell, as a flat index
    lengths = run_end - run_start
    within = np.arange(lengths.sum()) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    labels[np.repeat(starts, lengths) + within] = np.repeat(starts[firsts], lengths)
    return labels.reshape(rows, cols)
