"""What the scene shows: one of four views, `LiveState.view`, which is the one thing the
loop reads to know what to step, draw and feed the ISM panel with.

    training   `Dashboard.live`: the live world, run by the trainers' latest weights
    watching   `Dashboard.watched`: a catalog policy in a world of its own experiment
    arena      `Dashboard.arena`: 2-4 floors built alike, stepped in lockstep
    replay     `Dashboard.replay`: a recording at the timeline's decision

Each view keeps its object while another is on screen (it just is not stepped), so
closing a replay goes back to the arena or the watched policy where they were. Mixed
into `Dashboard`; all of it runs on the loop thread. No public methods here: those are
command handlers (see command_table.py).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ism_lab.dashboard.ism_panel import compute_isms, in_panel_order
from ism_lab.dashboard.live_world import hub_view
from ism_lab.dashboard.scene import Geometry, set_camera
from ism_lab.dashboard.settings import LAYOUT_LABELS, MODE_LABELS
from ism_lab.dashboard.state import VIEWS

if TYPE_CHECKING:
    from ism_lab.dashboard.live_world import LiveWorld


def _offline(env) -> np.ndarray:
    mask = np.zeros(env.n_robots, dtype=bool)
    mask[[i for i in env.comm.offline if i < env.n_robots]] = True
    return mask


class Views:
    # -- which view ---------------------------------------------------------------------------
    def _set_view(self, view: str) -> None:
        """Put `view` on screen: its floors shown, the others hidden, the camera over them."""
        assert view in VIEWS, view
        was_wide = self.arena_view.shown > 0
        self._abort_capture("the scene changed")
        self.state.view = view
        # sizes as the world on screen has them (a watched run's sensing square may differ)
        self.geom = self._shown_geometry()
        self.scene.geom = self.arena_view.geom = self.geom
        for floor in self.arena_view.floors:
            floor.geom = self.geom
        wide = self._floor_labels() if self._is_wide() else None
        if wide:
            self.scene.visible = False
            self.arena_view.show(wide)
        else:
            self.arena_view.hide()
            self.scene.visible = True
            if was_wide:  # back over one floor
                set_camera(self.server, (self.geom.floor, self.geom.floor), (0.0, 0.0))
        self.isms = None
        self._guarded(self._update_isms)

    def _shown_geometry(self) -> Geometry:
        view = self.state.view
        if view == "replay":
            m = self.replay.recording.floors[0]
            return Geometry(floor=m["floor"], robot_size=m["robot_size"], item_radius=m["item_radius"],
                            sensing=m["sensing_size"], laser_length=m["laser_length"],
                            laser_radius=m["laser_radius"], grid=m["ism_grid"])
        env = self.arena.floors[0].env if view == "arena" else self._shown_world().env
        return Geometry.from_config(env.world_cfg, env.ism_cfg)

    def _is_wide(self) -> bool:
        """Several floors on screen (the arena, or a recording of one)."""
        view = self.state.view
        return view == "arena" or (view == "replay" and self.replay is not None and self.replay.floors > 1)

    def _floor_labels(self) -> list[str]:
        if self.state.view == "arena":
            return self.arena.labels
        return self.replay.recording.labels

    def _shown_world(self) -> LiveWorld | None:
        """The live world on screen: the training one or a watched policy's; None for the
        arena and a replay."""
        view = self.state.view
        if view == "training":
            return self.live
        if view == "watching":
            return self.watched
        return None

    # -- one tick -------------------------------------------------------------------------------
    def _scene_speed(self) -> float:
        """Decisions per real-time decision: the replay's own speed, else the watch speed;
        0 for a paused replay (nothing is owed meanwhile)."""
        t = self.state.theatre
        if self.state.view == "replay":
            return t.replay_speed if t.replay_playing else 0.0
        return self.state.speed

    def _advance(self, steps: int) -> None:
        view = self.state.view
        t = self.state.theatre
        if view == "replay":
            if t.replay_playing and not self.replay.cursor.advance(steps):
                t.replay_playing = False  # the end: the picture stays on the last decision
            t.replay_decision = self.replay.cursor.position
            return
        if view == "arena":
            for _ in range(steps):
                self.arena.step()
                self._arena_recorded()
                self._captured_decision()
            return
        world = self._shown_world()

        def after(actions, rewards, done, info) -> None:
            self._record_decision(world, rewards)
            self._captured_decision()

        watched = self.recorder is not None or self.capture is not None
        world.step(steps, after=after if watched else None)

    def _draw(self, alpha: float = 1.0) -> None:
        """`alpha`: how far the live world is into its next decision (robots glide)."""
        view = self.state.view
        if self._is_wide():
            if view == "arena":
                floors = [{"snap": f.env.snapshot(0), "thickness": float(f.env.layout.thickness),
                           "offline": _offline(f.env)} for f in self.arena.floors]
            else:
                r = self.replay
                floors = [{"snap": r.frame(k), "thickness": float(m["thickness"])}
                          for k, m in enumerate(r.recording.floors)]
            self.arena_view.draw(floors)
        else:
            overlay = None
            if self.state.overlay and self.isms is not None:
                layer = ("robots", "packages", "trash").index(self.state.overlay_layer)
                overlay = self.isms[self.state.overlay][layer]
            if view == "replay":
                snap, thickness, offline = self.replay.frame(0), float(self.replay.recording.floors[0]["thickness"]), None
            else:
                world = self._shown_world()
                snap, thickness, offline = world.view(alpha), world.thickness, world.offline_mask()
            self.scene.draw(snap, thickness, overlay, self.state.overlay_layer, offline=offline)
        self._count_frame()

    def _update_isms(self) -> None:
        """The ISM panel: of the world on screen (the arena's or a recording's floor the
        Arena tab names), at the decision on screen."""
        view = self.state.view
        t = self.state.theatre
        hub, recorded = None, None
        if view == "arena":
            floor = self.arena.floors[min(t.arena_ism_floor, len(self.arena.floors) - 1)]
            snap, hub = floor.env.snapshot(0), hub_view(floor.env)
        elif view == "replay":
            k = min(t.arena_ism_floor, self.replay.floors - 1)
            snap = self.replay.frame(k)
            meta = self.replay.recording.floors[k]
            if snap["isms"] is not None and meta["mode"] == "shared" and len(snap["isms"]):
                recorded = in_panel_order(snap["isms"][0], meta["ism_layers"])  # what robot 0 received
        else:
            world = self._shown_world()
            snap, hub = world.snapshot(), world.hub_view()
        isms = compute_isms(snap, floor=self.geom.floor, grid=self.geom.grid, sensing=self.geom.sensing)
        if hub is not None:  # over a lossy network ISM-Shared is what the hub holds
            isms["shared"] = in_panel_order(hub["matrix"], hub["layers"])
        elif recorded is not None:
            isms["shared"] = recorded
        self.isms = isms
        self.isms_decision = t.replay_decision if view == "replay" else None
        self.ism_panel.update(isms, hub)

    # -- what the panels say about the scene ----------------------------------------------------
    def _scene_label(self) -> str:
        """A short name for what is on screen (recordings' and videos' file names)."""
        view = self.state.view
        if view == "arena":
            return " vs ".join(self.arena.labels)
        if view == "replay":
            return f"replay {self.replay.name}"
        if view == "watching":
            return self.watched.player.name
        return f"training {self.live.mode}"

    def _scene_text(self) -> str:
        view = self.state.view
        t = self.state.theatre
        rec = f" · **recording** {t.recording}" if t.recording else ""
        if view == "arena":
            a = self.arena
            return (f"**Scene: arena** · {len(a.floors)} floors, {LAYOUT_LABELS.get(a.layout, a.layout)}, "
                    f"{a.n_robots} robots, seed {a.seed} · decision {a.decisions:,}{rec}")
        if view == "replay":
            r = self.replay
            return f"**Scene: replay** · decision {r.cursor.position:,} / {r.cursor.last:,} · `{r.name}`"
        world = self._shown_world()
        if view == "watching":
            p = world.player
            return (f"**Scene: watching** `{p.name}` ({MODE_LABELS.get(world.mode, world.mode)}, "
                    f"{LAYOUT_LABELS.get(world.layout_name, world.layout_name)}, {world.n_robots} robots, "
                    f"{'most likely' if p.deterministic else 'sampled'} actions) · episode {world.episodes + 1}, "
                    f"decision {int(world.env.world.t[0]):,}{rec}")
        return f"**Scene: training world** ({MODE_LABELS[world.mode]} policy, latest weights){rec}"

    def _show_theatre(self) -> None:
        """The Runs and Arena tabs, the scene line and the timeline, from the state."""
        s, t = self.state, self.state.theatre
        names = {e.key: e.name for e in self.catalog}
        running = self.arena.labels if s.view == "arena" and self.arena is not None else None
        self.panels.arena.show_state(s, [names.get(k, k) for k in t.arena], running)
        world = self._shown_world()
        if t.robots is None and world is not None and s.view == "watching":
            self.panels.runs.robots.value = world.n_robots
        self._show_scene_line()

    def _show_scene_line(self) -> None:
        t = self.state.theatre
        self.panels.scene_bar.show(self._scene_text(), t.recording is not None, self.state.view != "replay")
        r = self.replay if self.state.view == "replay" else None
        if r is None:
            self.panels.replay_bar.show(False)
        else:
            self.panels.replay_bar.show(True, length=r.cursor.length, position=r.cursor.position,
                                        playing=t.replay_playing, speed=t.replay_speed,
                                        info=" vs ".join(f"{i + 1}. {label}"
                                                         for i, label in enumerate(r.recording.labels)))

    def _update_arena_numbers(self) -> None:
        if self.state.view == "replay" and self._is_wide():  # the recorded floors' running episodes
            lines = []
            for k in range(self.replay.floors):
                ep = self.replay.frame(k)["episode"]
                lines.append(f"episode score {float(ep['reward'].sum()):.1f} · packages "
                             f"{float(ep['packages'].sum()):.0f} · trash {float(ep['trash_cleaned'].sum()):.0f}")
            self.arena_view.set_scores(lines)
        if self.state.view != "arena" or self.arena is None:
            self.panels.arena.show_numbers([], [], [], 0.95)
            return
        a = self.arena
        board, results = a.scoreboard(), a.results()
        # bootstrap intervals: only when a row is added, or when another arena has started
        if self._summary_of != (a, len(results)):
            self._summary, self._summary_of = a.summary(), (a, len(results))
        self.panels.arena.show_numbers(board, self._summary, results, a.confidence)
        self.arena_view.set_scores([f"score {r['team_score']:.1f} · packages {r['packages']:.0f} · "
                                    f"trash {r['trash']:.0f}" for r in board])
