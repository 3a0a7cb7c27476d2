"""What the scene can show, each an object behind one small protocol, `View`:

    TrainingView   the live world, run by the trainers' latest weights
    WatchingView   a catalog policy playing in a world of its own experiment
    ArenaPlayView  2-4 floors built alike, stepped in lockstep
    ReplayView     a recording, at its timeline's decision

The loop asks the view on screen how fast it goes, to advance, what to draw and which
floor's ISM to show; the Record button and the video ask it what they capture; the
scene line asks it for its text. A view that cannot do something says so (a replay
cannot be recorded) with a `UserError`, and the defaults here are what a view that
has no such thing answers (no arena numbers, no timeline). `Stage` (stage.py) holds the
one on screen; switching view is replacing it.

A new view is one class here and the command that makes it: nothing else compares
what the view is. All of it runs on the loop thread.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ism_lab.dashboard.ism_panel import in_panel_order
from ism_lab.dashboard.live_world import hub_view
from ism_lab.dashboard.replay import ReplayCursor
from ism_lab.dashboard.scene import Geometry
from ism_lab.dashboard.settings import MODE_LABELS, layout_label
from ism_lab.errors import UserError
from ism_lab.theatre.film import arena_captioned, caption, film_recording
from ism_lab.drawing.frames import FloorScene
from ism_lab.theatre.recording import Recorder, received_isms, save_recording

if TYPE_CHECKING:
    from pathlib import Path

    from ism_lab.dashboard.live_world import LiveWorld
    from ism_lab.dashboard.state import LiveState, TheatreState
    from ism_lab.theatre.arena import Arena
    from ism_lab.theatre.recording import Recording

# `after(rewards)`: called after each decision while something watches them (a
# recording, a video); rewards of world 0, or None where the view keeps its own
AfterDecision = Callable[[object], None]


@dataclass
class IsmSource:
    """What the ISM panel shows: a snapshot to compute Eq. 2 from, and what ISM-Shared
    really is where it is not Algorithm 1 on that snapshot (a lossy hub's matrix, or
    what a recorded robot received)."""

    snap: dict
    hub: dict | None = None
    shared: np.ndarray | None = None
    decision: int | None = None  # the recording's decision it is of (a replay), else None


class Take:
    """A recording in progress of what a view plays (the Record button)."""

    def add(self, rewards) -> None:
        """After each decision; raises UserError when the recording cannot span it."""

    def __len__(self) -> int:
        raise NotImplementedError

    def save(self, path: Path, watched: list[Path]) -> int:
        """Write it to `path`; the number of decisions it holds."""
        raise NotImplementedError


class WorldTake(Take):
    def __init__(self, world: LiveWorld, label: str, policy: dict) -> None:
        self.world = world
        self.recorder = Recorder(label, policy=policy)
        self.recorder.add(world.env, 0)

    def add(self, rewards) -> None:
        self.recorder.add(self.world.env, 0, rewards[0])

    def __len__(self) -> int:
        return len(self.recorder)

    def save(self, path: Path, watched: list[Path]) -> int:
        save_recording(path, [self.recorder], watched)
        return len(self.recorder) - 1


class ArenaTake(Take):
    """The arena records its floors itself (`Arena.start_recording`)."""

    def __init__(self, arena: Arena) -> None:
        self.arena = arena
        arena.start_recording()

    def __len__(self) -> int:
        rec = self.arena.recorders
        return len(rec[0]) if rec else 0

    def save(self, path: Path, watched: list[Path]) -> int:
        self.arena.save_recording(path, watched)
        decisions = len(self) - 1
        self.arena.stop_recording()
        return decisions


class View:
    """The protocol; each method's default is what a view without that thing answers."""

    kind = ""  # what `LiveState.view` and `describe()` say (for tests and scripts; never compared here)
    # what the scene plays instead of the training, in words (the Train tab says it, and
    # "Train from here" says it is left); None: the training itself
    instead: str | None = None
    can_record = True
    world: LiveWorld | None = None  # the live world the World tab's tools edit, if this view has one

    def speed(self, state: LiveState) -> float:
        """Decisions per real-time decision (0: nothing is owed meanwhile)."""
        return state.speed

    def advance(self, steps: int, after: AfterDecision | None) -> None:
        raise NotImplementedError

    def geometry(self) -> Geometry:
        raise NotImplementedError

    def floor_labels(self) -> list[str] | None:
        """The names over the floors when several are on screen; None for one floor."""
        return None

    def frames(self, alpha: float) -> list[dict]:
        """What to draw, per floor: snap, thickness and (optionally) offline."""
        raise NotImplementedError

    def ism_source(self, floor: int) -> IsmSource:
        """What the ISM panel shows (`floor`: the Arena tab's pick, where there are several)."""
        raise NotImplementedError

    def label(self) -> str:
        """A short name for what is on screen (recordings' and videos' file names)."""
        raise NotImplementedError

    def text(self, rec: str) -> str:
        """The scene line over the tabs (`rec`: what it says of a recording in progress)."""
        raise NotImplementedError

    def start_take(self) -> Take:
        raise NotImplementedError

    def video_floors(self) -> list[FloorScene]:
        """The floors a video of the next decisions shows."""
        raise NotImplementedError

    def video_state(self) -> list[dict]:
        """One picture's states (one per floor), the way the scene has them now."""
        raise NotImplementedError

    def film_whole(self, path: Path, ism: bool, watched: list[Path]) -> tuple[Callable[[], Path], str] | None:
        """A video of a recording, filmed whole instead of the next decisions: what
        makes it, and what it is of; None for a view that plays on."""
        return None

    # -- what only some views have --------------------------------------------------------
    def set_robots(self, n: int) -> None:
        """Robots per floor (the Runs tab's control), where the view plays a catalog policy."""

    def reseed(self, seed: int) -> bool:
        """A new world seed, where the view plays a world of its own: True where it
        started anew, built again (what was recorded of it ends there)."""
        return False

    def set_deterministic(self, on: bool) -> None:
        """Most likely actions instead of sampled ones, where a catalog policy plays."""

    def arena_labels(self) -> list[str] | None:
        """The running arena's floors (the Arena tab says so)."""
        return None

    def own_team(self) -> int | None:
        """The team the policy on screen plays with (the Runs tab's robots, until set)."""
        return None

    def scores(self) -> list[str] | None:
        """One line under each floor, where there are several."""
        return None

    def arena_numbers(self) -> tuple[list, list, list, float] | None:
        """The Arena tab's scoreboard, summary, results and confidence."""
        return None

    def timeline(self) -> ReplayView | None:
        """The replay whose timeline is over the tabs."""
        return None


class WorldView(View):
    """A live world on screen: training's, or a watched policy's."""

    world: LiveWorld

    def __init__(self, world: LiveWorld) -> None:
        self.world = world

    def advance(self, steps: int, after: AfterDecision | None) -> None:
        self.world.step(steps, after=None if after is None else (lambda actions, rewards, done, info: after(rewards)))

    def geometry(self) -> Geometry:
        return Geometry.from_config(self.world.env.world_cfg, self.world.env.ism_cfg)

    def frames(self, alpha: float) -> list[dict]:
        w = self.world
        return [{"snap": w.view(alpha), "thickness": w.thickness, "offline": w.offline_mask()}]

    def ism_source(self, floor: int) -> IsmSource:
        return IsmSource(self.world.snapshot(), hub=self.world.hub_view())

    def policy(self) -> dict:
        raise NotImplementedError

    def start_take(self) -> Take:
        return WorldTake(self.world, self.label(), self.policy())

    def video_floors(self) -> list[FloorScene]:
        return [FloorScene.of_env(self.world.env, self.label())]

    def video_state(self) -> list[dict]:
        world = self.world
        snap = world.snapshot()
        isms = received_isms(world.env, 0)
        snap["isms"] = None if isms is None else np.array(isms, np.float32)
        st = world.env.world.robots.stats
        snap["caption"] = caption(
            world.episodes + 1,
            int(world.env.world.t[0]),
            float(st["reward"][0].sum()),
            float(st["packages"][0].sum()),
            float(st["trash_cleaned"][0].sum()),
        )
        return [snap]


class TrainingView(WorldView):
    kind = "training"

    def label(self) -> str:
        return f"training {self.world.mode}"

    def text(self, rec: str) -> str:
        return f"**Scene: training world** ({MODE_LABELS[self.world.mode]} policy, latest weights){rec}"

    def policy(self) -> dict:
        w = self.world
        return {
            "name": f"training {MODE_LABELS[w.mode]}",
            "kind": "trained",
            "mode": w.mode,
            "steps": w.weights_step.get(w.mode),
        }


class WatchingView(WorldView):
    kind = "watching"
    instead = "the watched policy"

    def label(self) -> str:
        return self.world.player.name

    def text(self, rec: str) -> str:
        world = self.world
        p = world.player
        return (
            f"**Scene: watching** `{p.name}` ({MODE_LABELS.get(world.mode, world.mode)}, "
            f"{layout_label(world.layout_name)}, {world.n_robots} robots, "
            f"{'most likely' if p.deterministic else 'sampled'} actions) · episode {world.episodes + 1}, "
            f"decision {int(world.env.world.t[0]):,}{rec}"
        )

    def policy(self) -> dict:
        return self.world.player.describe()

    def set_robots(self, n: int) -> None:
        if n != self.world.n_robots:
            self.world.set_team_size(n)

    def reseed(self, seed: int) -> bool:
        self.world.reset(seed)  # the same world, from its start: a recording goes on
        return False

    def set_deterministic(self, on: bool) -> None:
        self.world.player.deterministic = on

    def own_team(self) -> int | None:
        return self.world.n_robots


class ArenaPlayView(View):
    kind = "arena"
    instead = "the arena"

    def __init__(self, arena: Arena, rebuild: Callable[..., Arena]) -> None:
        """`rebuild(n_robots=, seed=)`: the same picks as a new arena (the Arena tab's)."""
        self.arena = arena
        self.rebuild = rebuild
        self._summary: list[dict] = []
        self._summary_of = -1  # the number of result rows the summary is of

    def advance(self, steps: int, after: AfterDecision | None) -> None:
        for _ in range(steps):
            self.arena.step()
            if after is not None:
                after(None)

    def geometry(self) -> Geometry:
        env = self.arena.floors[0].env
        return Geometry.from_config(env.world_cfg, env.ism_cfg)

    def floor_labels(self) -> list[str] | None:
        return self.arena.labels

    def frames(self, alpha: float) -> list[dict]:
        return [
            {"snap": f.env.snapshot(0), "thickness": float(f.env.layout.thickness), "offline": f.env.offline_mask()}
            for f in self.arena.floors
        ]

    def ism_source(self, floor: int) -> IsmSource:
        f = self.arena.floors[min(floor, len(self.arena.floors) - 1)]
        return IsmSource(f.env.snapshot(0), hub=hub_view(f.env))

    def label(self) -> str:
        return " vs ".join(self.arena.labels)

    def text(self, rec: str) -> str:
        a = self.arena
        return (
            f"**Scene: arena** · {len(a.floors)} floors, {layout_label(a.layout)}, "
            f"{a.n_robots} robots, seed {a.seed} · decision {a.decisions:,}{rec}"
        )

    def start_take(self) -> Take:
        return ArenaTake(self.arena)

    def video_floors(self) -> list[FloorScene]:
        return [FloorScene.of_env(f.env, f.label) for f in self.arena.floors]

    def video_state(self) -> list[dict]:
        return arena_captioned(self.arena)

    def set_robots(self, n: int) -> None:
        self.arena.set_team_size(n)  # every floor gets the new team (a new episode everywhere), or none does

    def reseed(self, seed: int) -> bool:
        """The arena starts again on the new world (its numbers too): built whole first,
        or refused with nothing changed. A recording in progress keeps the old arena."""
        self.arena = self.rebuild(n_robots=self.arena.n_robots, seed=seed)
        self._summary, self._summary_of = [], -1
        return True

    def set_deterministic(self, on: bool) -> None:
        for floor in self.arena.floors:
            floor.player.deterministic = on  # every floor alike: the lockstep holds

    def arena_labels(self) -> list[str] | None:
        return self.arena.labels

    def scores(self) -> list[str] | None:
        return [
            f"score {r['team_score']:.1f} · packages {r['packages']:.0f} · trash {r['trash']:.0f}"
            for r in self.arena.scoreboard()
        ]

    def arena_numbers(self) -> tuple[list, list, list, float] | None:
        a = self.arena
        board, results = a.scoreboard(), a.results()
        if self._summary_of != len(results):  # bootstrap intervals: only when a row is added
            self._summary, self._summary_of = a.summary(), len(results)
        return board, self._summary, results, a.confidence


class ReplayView(View):
    """A recording on screen and where its timeline is; `back`: the view Close goes back to."""

    kind = "replay"
    instead = "the replay"
    can_record = False

    def __init__(self, recording: Recording, name: str, theatre: TheatreState, back: View) -> None:
        self.recording = recording
        self.name = name  # the recording's file name
        self.cursor = ReplayCursor(len(recording))
        self.theatre = theatre
        self.back = back

    @property
    def floors(self) -> int:
        return len(self.recording.floors)

    def frame(self, floor: int = 0) -> dict:
        return self.recording.frame(self.cursor.position, floor)

    def speed(self, state: LiveState) -> float:
        t = self.theatre
        return t.replay_speed if t.replay_playing else 0.0

    def advance(self, steps: int, after: AfterDecision | None) -> None:
        t = self.theatre
        if t.replay_playing and not self.cursor.advance(steps):
            t.replay_playing = False  # the end: the picture stays on the last decision
        t.replay_decision = self.cursor.position

    def geometry(self) -> Geometry:
        m = self.recording.floors[0]
        return Geometry(
            floor=m["floor"],
            robot_size=m["robot_size"],
            item_radius=m["item_radius"],
            sensing=m["sensing_size"],
            laser_length=m["laser_length"],
            laser_radius=m["laser_radius"],
            grid=m["ism_grid"],
        )

    def floor_labels(self) -> list[str] | None:
        return self.recording.labels if self.floors > 1 else None

    def frames(self, alpha: float) -> list[dict]:
        return [
            {"snap": self.frame(k), "thickness": float(m["thickness"])} for k, m in enumerate(self.recording.floors)
        ]

    def ism_source(self, floor: int) -> IsmSource:
        k = min(floor, self.floors - 1)
        snap = self.frame(k)
        meta = self.recording.floors[k]
        shared = None
        if snap["isms"] is not None and meta["mode"] == "shared" and len(snap["isms"]):
            shared = in_panel_order(snap["isms"][0], meta["ism_layers"])  # what robot 0 received
        return IsmSource(snap, shared=shared, decision=self.theatre.replay_decision)

    def label(self) -> str:
        return f"replay {self.name}"

    def text(self, rec: str) -> str:
        return f"**Scene: replay** · decision {self.cursor.position:,} / {self.cursor.last:,} · `{self.name}`"

    def start_take(self) -> Take:
        raise UserError("this is a recording already: close the replay to record the live world or the arena")

    def film_whole(self, path: Path, ism: bool, watched: list[Path]) -> tuple[Callable[[], Path], str] | None:
        recording, watched = self.recording, list(watched)
        return (
            lambda: film_recording(path, recording, ism=ism, watched=watched),
            f"{self.name} ({len(recording) - 1:,} decisions)",
        )

    def scores(self) -> list[str] | None:
        if self.floors < 2:
            return None
        lines = []
        for k in range(self.floors):  # the recorded floors' running episodes
            ep = self.frame(k)["episode"]
            lines.append(
                f"episode score {float(ep['reward'].sum()):.1f} · packages "
                f"{float(ep['packages'].sum()):.0f} · trash {float(ep['trash_cleaned'].sum()):.0f}"
            )
        return lines

    def timeline(self) -> ReplayView | None:
        return self
