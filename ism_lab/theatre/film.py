"""Films: floors into a video file, from whatever plays them.

    film_states(path, scenes, states)       per picture, one state per floor (a snapshot
                                            dict, optionally with caption and isms): the
                                            dashboard's Export tab calls this
    film_arena(path, arena, decisions)      play an arena that many decisions and film it
    film_recording(path, recording)         replay a recording

The ISM drawn beside a floor is the one its robots received (robot 0's: on a perfect
network every robot gets the same); a local-mode floor receives none and says so.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np

from ism_lab.errors import UserError
from ism_lab.drawing.frames import FloorScene, Painter, caption
from ism_lab.theatre.video import VideoWriter, check_video_path


def _with_ism(state: dict) -> dict:
    if "ism" not in state:
        isms = state.get("isms")
        state = {**state, "ism": None if isms is None or len(isms) == 0 else np.asarray(isms)[0]}
    return state


def film_states(
    path: str | Path,
    scenes: list[FloorScene],
    states: Iterable[list[dict]],
    *,
    fps: float = 10.0,
    ism: bool = False,
    floor_px: int = 480,
    watched=(),
) -> Path:
    """One picture per item of `states` (a list with one state dict per floor of
    `scenes`) into `path` (.mp4 or .gif); refused inside any of the `watched` folders."""
    from ism_lab.theatre.catalog import ensure_outside

    check_video_path(path)
    ensure_outside(path, watched)
    painter = Painter(scenes, ism=ism, floor_px=floor_px)
    with VideoWriter(path, fps) as out:
        for per_floor in states:
            out.append(painter.paint([_with_ism(s) for s in per_floor]))
    return out.path


def check_decisions(decisions: int) -> int:
    if int(decisions) < 1:
        raise UserError(f"--decisions must be at least 1 (got {decisions})")
    return int(decisions)


def arena_captioned(arena) -> list[dict]:
    """Each floor of the arena as it is now, captioned with its episode and its total."""
    states = []
    for snap, score in zip(arena.snapshots(), arena.scoreboard()):
        snap["caption"] = caption(
            score["episode"],
            score["episode_decision"],
            score["episode_team_score"],
            score["episode_packages"],
            score["episode_trash"],
            score["team_score"],
        )
        states.append(snap)
    return states


def arena_states(arena, decisions: int):
    """The arena as it is, then after each of `decisions` decisions, captioned."""
    yield arena_captioned(arena)
    for _ in range(decisions):
        arena.step()
        yield arena_captioned(arena)


def film_arena(
    path: str | Path, arena, decisions: int, *, fps: float = 10.0, ism: bool = False, floor_px: int = 480, watched=()
) -> Path:
    """Play `arena` for `decisions` decisions and film every floor side by side
    (decisions + 1 pictures: the start, then each decision)."""
    check_video_path(path)
    decisions = check_decisions(decisions)
    scenes = [FloorScene.of_env(f.env, f.label) for f in arena.floors]
    return film_states(
        path, scenes, arena_states(arena, decisions), fps=fps, ism=ism, floor_px=floor_px, watched=watched
    )


def recording_states(recording, start: int = 0, stop: int | None = None):
    """The recording's frames start..stop-1, every floor, captioned with the running
    episode's score and the team's total since the recording began."""
    stop = len(recording) if stop is None else min(stop, len(recording))
    floors = range(len(recording.floors))
    totals = [np.cumsum(recording.array("reward", k).sum(axis=1, dtype=np.float64)) for k in floors]
    steps = [recording.array("step", k) for k in floors]
    # episodes counted from the recording's start: a new one wherever the step count falls
    episodes = [1 + np.concatenate([[0], np.cumsum(np.diff(s) < 0)]) for s in steps]
    for i in range(start, stop):
        states = []
        for k in floors:
            fr = recording.frame(i, k)
            ep = fr["episode"]
            fr["caption"] = caption(
                int(episodes[k][i]),
                fr["step"],
                float(ep["reward"].sum()),
                float(ep["packages"].sum()),
                float(ep["trash_cleaned"].sum()),
                float(totals[k][i]),
            )
            states.append(fr)
        yield states


def film_recording(
    path: str | Path,
    recording,
    *,
    fps: float = 10.0,
    ism: bool = False,
    floor_px: int = 480,
    start: int = 0,
    stop: int | None = None,
    watched=(),
) -> Path:
    check_video_path(path)
    scenes = [FloorScene.of_meta(m, recording.array("walls", k)) for k, m in enumerate(recording.floors)]
    return film_states(
        path, scenes, recording_states(recording, start, stop), fps=fps, ism=ism, floor_px=floor_px, watched=watched
    )
