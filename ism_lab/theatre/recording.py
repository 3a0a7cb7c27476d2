"""Recordings: every decision of one or more floors (an arena's, or the live world's
one) in one compressed file, to replay on a timeline or film without the world.

The format: a NumPy `.npz` archive (a zip of `.npy` arrays, deflate-compressed), read
with `allow_pickle=False` so a file never runs code. It holds

    meta                 uint8: UTF-8 JSON: format "ism-lab-recording", version, and per
                         floor what it takes to draw it (label, policy, layout, floor and
                         wall thickness, robot and item sizes, sensing square, laser, ISM
                         grid and layers, mode, network, occlusion, seeds)
    f<k>/walls           float64 (W, 2, 2): the floor's walls as the recording started
    f<k>/wall_sets       float64 (S, W', 2, 2), NaN-padded, and f<k>/wall_set int16 (T,):
                         only where the walls changed (a changing layout's doors, moving
                         walls, switch): each distinct set of walls, and which one stood
                         at each decision
    f<k>/door_sets       float64 (S, D', 2, 2), NaN-padded, f<k>/door_set int16 (T,) and
                         f<k>/doors_closed bool (T, D'): only where the floor had doors (a
                         changing layout's, drawn as doors): each distinct set of door
                         segments, which one the layout had at each decision, and which
                         of them were closed; a recording without them has no doors
    f<k>/n_robots        int16 (T,): the team on the floor at each decision
    f<k>/robots          float32 (T, N, 2)     f<k>/headings        float32 (T, N)
    f<k>/frozen          bool (T, N)           f<k>/lasers          bool (T, N)
    f<k>/laser_lengths   float32 (T, N)        f<k>/step            int32 (T,): decision in episode
    f<k>/packages        float32 (T, P, 2)     f<k>/packages_active bool (T, P)
    f<k>/trash           float32 (T, K, 2)     f<k>/trash_active    bool (T, K)
    f<k>/reward          float32 (T, N): each robot's reward for the decision that led there
    f<k>/episode         float32 (T, N, 6): each robot's running episode sums (world.robots.EPISODE_STATS)
    f<k>/ism             (T, N, L, d, d): the ISM each robot received (what it acts on next):
                         uint8 or uint16 counts where they fit, else float16; absent in
                         local mode, where robots receive none

Frame t is the world after t decisions (frame 0: as the recording started). A team or an
item count that changes mid-recording (the dashboard's edits) does not break it: arrays
are padded to the largest team and slot count, and `n_robots` and the active masks say
what was there, so one timeline spans any edit, and so do walls that change with the
layout's clock (`wall_sets`). A new layout chosen by hand, mode or floor size is a new
recording: `Recorder.add` refuses to go on across one, naming what changed.

Size: 1000 decisions of 4 robots (25 packages, 10 trash, office layout) take 0.05 MB
with the greedy policy and 0.07 MB with random actions in shared or global mode, 0.03 to
0.06 MB in local mode: positions change little from one decision to the next and the
matrices compress to almost nothing (`tests/test_theatre_recording.py` checks < 10 MB).

Why not viser's own scene recording: `ViserServer.get_scene_serializer()` (viser 1.1.1)
records the scene messages the server sends (node additions and updates, GUI messages
filtered out) into a zstd-compressed msgpack `.viser` file that only viser's own
playback client can play. It needs a running server, captures what was drawn (30 poses
a second), not the state it was drawn from, and leaves out the GUI, where our ISM panel
lives. It could not drive the ISM panel, a timeline of our own state, or the offline
video, and a change to how the scene is drawn would make old files replay the old
drawing. A recording of the state serves all three and stays small.
"""

from __future__ import annotations

import io
import json
import time
import zipfile
import zlib
from pathlib import Path

import numpy as np

from ism_lab.drawing.doors import NO_DOORS
from ism_lab.errors import UserError
from ism_lab.files import atomic_write_bytes
from ism_lab.world.robots import EPISODE_STATS

FORMAT = "ism-lab-recording"
VERSION = 1
SUFFIX = ".npz"
PER_ROBOT = ("robots", "headings", "frozen", "lasers", "laser_lengths", "reward", "episode")
ITEMS = ("packages", "trash")


def _ism_version() -> str:
    try:
        from importlib.metadata import version

        return version("ism_lab")
    except Exception:  # noqa: BLE001 - a label in the metadata only
        return "unknown"


def received_isms(env, e: int = 0) -> np.ndarray | None:
    """The ISM each robot of world e received (N, L, d, d) as counts: the hub's copy per
    robot over an imperfect network, else the one matrix all got. None where the robots
    act on no matrix: Local, CommNet, and MAPPO (its critic's map is training's alone)."""
    if not env.method.actor_reads_ism:
        return None
    if env.hub is not None:
        return np.array(env.hub.received[e])
    seen = env.seen  # what the robots observed at the env's last look (None before the first)
    w = env.world
    fresh = (
        seen is not None
        and seen["packages"].shape[1:] == (env.n_robots, w.packages.pos.shape[1])
        and seen["trash"].shape[1:] == (env.n_robots, w.trash.pos.shape[1])
    )
    if env.mode == "shared" and fresh:
        m = env.ism("shared", seen["packages"], seen["trash"])[e]
    else:  # global, or an env that has not looked since an edit (or at all): the world's now
        m = env.ism(env.mode)[e]
    return np.broadcast_to(m, (env.n_robots, *m.shape))


def floor_meta(env, label: str, policy: dict | None = None) -> dict:
    """What it takes to draw and describe a floor, from its env."""
    w, c = env.world_cfg, env.ism_cfg
    return {
        "label": label,
        "policy": policy or {},
        "layout": env.world.base_layout.name,  # the layout the world is built on (through a switch)
        "mode": env.mode,
        "comm": env.comm.model_dump(mode="json") if env.method.radio else None,
        "occlusion": bool(w.sensing.occlusion),
        "floor": float(w.floor),
        "thickness": float(env.layout.thickness),
        "robot_size": float(w.robot_size),
        "item_radius": float(w.item_radius),
        "sensing_size": float(w.sensing.size),
        "laser_radius": float(w.laser.radius),
        "laser_length": float(w.laser.length),
        "episode_length": int(w.episode_length),
        "decision_dt": float(w.decision_dt),
        "ism_layers": list(c.layers),
        "ism_grid": int(c.grid),
        "ism_scale": float(c.scale),
        "ism_clip": c.clip,
        "seed": int(env.seed),
        "respawn_seed": env.respawn_seed,
    }


class Recorder:
    """Collects one floor's decisions: `add(env, e)` after the reset and after every
    decision, then `save(path)` (or `save_recording(path, [recorders...])` for an arena)."""

    def __init__(self, label: str = "floor", *, policy: dict | None = None):
        self.label, self.policy = label, policy
        self.meta: dict | None = None
        self.walls: np.ndarray | None = None
        self.wall_sets: list[np.ndarray] = []  # each distinct set of walls seen, in order
        self.door_sets: list[np.ndarray] = []  # each distinct set of door segments seen, in order
        self.frames: list[dict] = []

    def __len__(self) -> int:
        return len(self.frames)

    def _check_same_floor(self, env) -> None:
        meta = floor_meta(env, self.label, self.policy)
        if self.meta is None:
            self.meta, self.walls = meta, np.array(env.layout.walls, dtype=np.float64)
            return
        for key in ("layout", "mode", "floor", "thickness", "ism_grid", "ism_layers"):
            if meta[key] != self.meta[key]:
                raise UserError(
                    f"the {key.replace('_', ' ')} changed ({self.meta[key]} -> {meta[key]}) during the "
                    f"recording of {self.label}: save it and start a new one"
                )

    @staticmethod
    def _index_in(sets: list[np.ndarray], segments: np.ndarray) -> int:
        """The index of `segments` among the `sets` seen so far (a new one is added)."""
        if sets and np.array_equal(sets[-1], segments):
            return len(sets) - 1
        for i, seen in enumerate(sets):
            if np.array_equal(seen, segments):
                return i
        sets.append(np.array(segments, dtype=np.float64))
        return len(sets) - 1

    def add(self, env, e: int = 0, reward=None) -> None:
        """World e of `env` as it is now; `reward` (N,): what each robot got for the
        decision that led here (0 if not given)."""
        self._check_same_floor(env)
        w = env.world
        n = env.n_robots
        pk, tr = w.packages, w.trash
        isms = received_isms(env, e)
        self.frames.append(
            {
                "robots": w.pos[e].astype(np.float32),
                "headings": w.angle[e].astype(np.float32),
                "frozen": w.frozen_left[e] > 0,
                "lasers": w.laser_on[e].copy(),
                "laser_lengths": w.robots.laser_length[e].astype(np.float32),
                "reward": np.zeros(n, np.float32) if reward is None else np.asarray(reward, np.float32).reshape(n),
                "episode": w.robots.episode[e].astype(np.float32),
                "packages": pk.pos[e].astype(np.float32),
                "packages_active": pk.active[e].copy(),
                "trash": tr.pos[e].astype(np.float32),
                "trash_active": tr.active[e].copy(),
                "step": int(w.t[e]),
                "n_robots": n,
                "ism": None if isms is None else np.array(isms, np.float32),
                "wall_set": self._index_in(self.wall_sets, w.walls),
                "door_set": self._index_in(self.door_sets, w.layout.doors),
                "doors_closed": w.layout.doors_closed,
            }
        )

    def arrays(self) -> dict[str, np.ndarray | None]:
        """The floor's arrays, padded to the largest team and slot count."""
        if not self.frames:
            raise UserError(f"nothing recorded on {self.label} yet")
        T, fr = len(self.frames), self.frames
        N = max(f["n_robots"] for f in fr)
        out: dict[str, np.ndarray | None] = {
            "walls": self.walls,
            "n_robots": np.array([f["n_robots"] for f in fr], np.int16),
            "step": np.array([f["step"] for f in fr], np.int32),
        }
        if len(self.wall_sets) > 1:
            out["wall_sets"] = _padded(self.wall_sets, max(len(ws) for ws in self.wall_sets))
            out["wall_set"] = np.array([f["wall_set"] for f in fr], np.int16)
        D = max(len(ds) for ds in self.door_sets)
        if D:
            out["door_sets"] = _padded(self.door_sets, D)
            out["door_set"] = np.array([f["door_set"] for f in fr], np.int16)
            closed = np.zeros((T, D), bool)
            for t, f in enumerate(fr):
                closed[t, : len(f["doors_closed"])] = f["doors_closed"]
            out["doors_closed"] = closed
        for key in PER_ROBOT:
            first = fr[0][key]
            arr = np.zeros((T, N, *first.shape[1:]), dtype=first.dtype)
            for t, f in enumerate(fr):
                arr[t, : f["n_robots"]] = f[key]
            out[key] = arr
        for kind in ITEMS:
            K = max(len(f[kind]) for f in fr)
            pos, active = np.zeros((T, K, 2), np.float32), np.zeros((T, K), bool)
            for t, f in enumerate(fr):
                k = len(f[kind])
                pos[t, :k], active[t, :k] = f[kind], f[f"{kind}_active"]
            out[kind], out[f"{kind}_active"] = pos, active
        if fr[0]["ism"] is not None:
            ism = np.zeros((T, N, *fr[0]["ism"].shape[1:]), np.float32)
            for t, f in enumerate(fr):
                ism[t, : f["n_robots"]] = f["ism"]
            out["ism"] = _compact_counts(ism)
        return out

    def save(self, path: str | Path, watched=()) -> Path:
        return save_recording(path, [self], watched)


def _padded(sets: list[np.ndarray], width: int) -> np.ndarray:
    """Sets of segments (K_i, 2, 2) as one array (S, width, 2, 2), NaN past each set's end."""
    out = np.full((len(sets), width, 2, 2), np.nan)
    for i, segments in enumerate(sets):
        out[i, : len(segments)] = segments
    return out


def _compact_counts(a: np.ndarray) -> np.ndarray:
    """Counts as the smallest unsigned integer type that holds them exactly, else float16."""
    if np.all(a == np.round(a)) and a.min(initial=0) >= 0:
        top = a.max(initial=0)
        if top <= np.iinfo(np.uint8).max:
            return a.astype(np.uint8)
        if top <= np.iinfo(np.uint16).max:
            return a.astype(np.uint16)
    return a.astype(np.float16)


def save_recording(path: str | Path, recorders: list[Recorder], watched=()) -> Path:
    """One file of several floors recorded in lockstep (an arena), atomically; refused
    inside any of the `watched` folders."""
    from ism_lab.theatre.catalog import ensure_outside

    path = Path(path)
    ensure_outside(path, watched)
    if path.suffix != SUFFIX:
        raise UserError(f"a recording is a {SUFFIX} file, got {path.name}")
    lengths = {len(r) for r in recorders}
    if not recorders or len(lengths) != 1 or 0 in lengths:
        raise UserError(f"nothing to save: the floors hold {sorted(lengths)} decisions (need the same, at least 1)")
    arrays = {}
    for k, r in enumerate(recorders):
        arrays.update({f"f{k}/{name}": a for name, a in r.arrays().items()})
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "ism_lab": _ism_version(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "decisions": lengths.pop(),
        "floors": [r.meta for r in recorders],
    }
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]  # numpy's stub takes the first keyword for allow_pickle
    atomic_write_bytes(path, buf.getvalue())
    return path


# ----------------------------------------------------------------------------- reading

_REQUIRED = ("walls", "n_robots", "step", *PER_ROBOT, "packages", "packages_active", "trash", "trash_active")


class Recording:
    """A recording read back: `len(rec)` frames, `rec.frame(i, floor)`, `rec.floors`."""

    def __init__(self, path: Path, meta: dict, arrays: dict[str, np.ndarray]):
        self.path, self.meta = path, meta
        self.floors: list[dict] = meta["floors"]
        self._a = arrays

    def __len__(self) -> int:
        return int(self.meta["decisions"])

    @property
    def labels(self) -> list[str]:
        return [f["label"] for f in self.floors]

    def array(self, name: str, floor: int = 0) -> np.ndarray:
        return self._a[f"f{floor}/{name}"]

    def frame(self, i: int, floor: int = 0) -> dict:
        """The world after i decisions as `BatchEnv.snapshot` gives it (float32 positions),
        plus `isms` (N, L, d, d) counts as float32 or None, `reward` (N,) and
        `episode` {stat: (N,)} (the running episode's sums)."""
        T = len(self)
        if not -T <= i < T:
            raise IndexError(f"frame {i} of a recording of {T}")
        if not 0 <= floor < len(self.floors):
            raise IndexError(f"floor {floor} of a recording of {len(self.floors)}")
        a = lambda name: self._a[f"f{floor}/{name}"]  # noqa: E731
        n = int(a("n_robots")[i])
        ep = a("episode")[i, :n]
        out = {
            "robots": a("robots")[i, :n],
            "headings": a("headings")[i, :n],
            "frozen": a("frozen")[i, :n],
            "lasers": a("lasers")[i, :n],
            "laser_lengths": a("laser_lengths")[i, :n],
            "packages": a("packages")[i][a("packages_active")[i]],
            "trash": a("trash")[i][a("trash_active")[i]],
            "walls": self._walls(i, floor),
            **self._doors(i, floor),
            "step": int(a("step")[i]),
            "reward": a("reward")[i, :n],
            "episode": {k: ep[:, j] for j, k in enumerate(EPISODE_STATS)},
            "isms": None,
        }
        if f"f{floor}/ism" in self._a:
            out["isms"] = a("ism")[i, :n].astype(np.float32)
        return out

    def _walls(self, i: int, floor: int) -> np.ndarray:
        """The walls that stood at frame i (W, 2, 2)."""
        if f"f{floor}/wall_set" not in self._a:
            return self._a[f"f{floor}/walls"]
        walls = self._a[f"f{floor}/wall_sets"][int(self._a[f"f{floor}/wall_set"][i])]
        return walls[~np.isnan(walls).any(axis=(1, 2))]

    def _doors(self, i: int, floor: int) -> dict[str, np.ndarray]:
        """The doors at frame i, as a snapshot has them: `doors` (D, 2, 2) and
        `doors_closed` (D,); none in a recording of a floor without doors (or made before
        doors were recorded, whose closed doors are drawn as the walls they were)."""
        if f"f{floor}/door_set" not in self._a:
            return {"doors": NO_DOORS, "doors_closed": np.zeros(0, bool)}
        doors = self._a[f"f{floor}/door_sets"][int(self._a[f"f{floor}/door_set"][i])]
        there = ~np.isnan(doors).any(axis=(1, 2))
        return {"doors": doors[there], "doors_closed": self._a[f"f{floor}/doors_closed"][i][there]}


def _refuse(path: Path, why: str) -> UserError:
    return UserError(f"{path} is not a readable ism-lab recording: {why}")


def load_recording(path: str | Path) -> Recording:
    """Read and check a recording; a corrupt, truncated, foreign or other-version file
    is refused with one message."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"no recording at {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}  # read everything now: a bad zip fails here, not later
        for a in arrays.values():
            a.flags.writeable = False  # frames are views into these: look, do not touch
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise _refuse(path, f"corrupt or truncated ({type(exc).__name__}: {str(exc)[:120]})") from None
    if "meta" not in arrays:
        raise _refuse(path, "it has no ism-lab metadata")
    try:
        meta = json.loads(arrays.pop("meta").tobytes().decode())
    except (ValueError, UnicodeDecodeError):
        raise _refuse(path, "its metadata is corrupt") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise _refuse(path, f"format {meta.get('format') if isinstance(meta, dict) else None!r}, not {FORMAT!r}")
    if meta.get("version") != VERSION:
        raise UserError(
            f"{path} was written in recording format version {meta.get('version')!r} (by ism-lab "
            f"{meta.get('ism_lab', '?')}); this ism-lab reads version {VERSION}: replay it with the "
            "version that wrote it"
        )
    _check_shapes(path, meta, arrays)
    return Recording(path, meta, arrays)


def _check_shapes(path: Path, meta: dict, arrays: dict) -> None:
    floors, T = meta.get("floors"), meta.get("decisions")
    if not isinstance(floors, list) or not floors or not isinstance(T, int) or T < 1:
        raise _refuse(path, "its metadata names no floors or no decisions")
    for k in range(len(floors)):
        missing = [n for n in _REQUIRED if f"f{k}/{n}" not in arrays]
        if missing:
            raise _refuse(path, f"floor {k} lacks {', '.join(missing)}")
        a = {n: arrays[f"f{k}/{n}"] for n in _REQUIRED}
        N = a["robots"].shape[1] if a["robots"].ndim == 3 else -1
        bad = [n for n in _REQUIRED if n != "walls" and a[n].shape[:1] != (T,)]
        bad += [n for n in PER_ROBOT if a[n].ndim < 2 or a[n].shape[1] != N]
        if a["n_robots"].size and (a["n_robots"].min() < 1 or a["n_robots"].max() > N):
            bad.append("n_robots")
        for kind in ITEMS:
            if a[kind].shape[:2] != a[f"{kind}_active"].shape:
                bad.append(kind)
        if _bad_wall_sets(arrays.get(f"f{k}/wall_sets"), arrays.get(f"f{k}/wall_set"), T):
            bad.append("wall sets")
        if _bad_door_sets(
            arrays.get(f"f{k}/door_sets"), arrays.get(f"f{k}/door_set"), arrays.get(f"f{k}/doors_closed"), T
        ):
            bad.append("door sets")
        ism = arrays.get(f"f{k}/ism")
        if ism is not None and (ism.ndim != 5 or ism.shape[:2] != (T, N)):
            bad.append("ism")
        if bad:
            raise _refuse(path, f"floor {k}'s {', '.join(sorted(set(bad)))} do not fit {T} decisions of {N} robots")


def _bad_wall_sets(sets: np.ndarray | None, which: np.ndarray | None, T: int) -> bool:
    """Whether a floor's changing walls (both arrays, or neither) do not fit T decisions."""
    if sets is None or which is None:
        return (sets is None) != (which is None)
    if sets.ndim != 4 or sets.shape[2:] != (2, 2) or which.shape != (T,):
        return True
    return bool(which.size) and (int(which.min()) < 0 or int(which.max()) >= len(sets))


def _bad_door_sets(sets: np.ndarray | None, which: np.ndarray | None, closed: np.ndarray | None, T: int) -> bool:
    """Whether a floor's doors (all three arrays, or none) do not fit T decisions."""
    if sets is None or which is None or closed is None:
        return not (sets is None and which is None and closed is None)
    if _bad_wall_sets(sets, which, T):
        return True
    return closed.dtype != bool or closed.shape != (T, sets.shape[1])
