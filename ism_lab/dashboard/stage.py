"""The stage: the view on screen (views.py) and how it reaches the browser: the scene
(one floor) or the arena's floors, the camera, the ISM panel, the scene line over the
tabs, the replay's timeline and the floors' scores.

It also keeps the views that are not on screen but can come back: the training view
(always), the latest watched policy and the latest arena, so closing a replay goes back
to the view it replaced, and stopping the arena goes back to the watched policy where it
was. Switching view is `show(view)`; only the loop thread calls anything here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ism_lab.dashboard.ism_panel import LAYERS, compute_isms, in_panel_order
from ism_lab.dashboard.panels import train_note
from ism_lab.dashboard.scene import set_camera
from ism_lab.dashboard.views import ArenaPlayView, ReplayView, TrainingView, View, WatchingView

if TYPE_CHECKING:
    import viser

    from ism_lab.dashboard.arena_view import ArenaView
    from ism_lab.dashboard.ism_panel import IsmPanel
    from ism_lab.dashboard.live_world import LiveWorld
    from ism_lab.dashboard.panels import Panels
    from ism_lab.dashboard.scene import Geometry, SceneView
    from ism_lab.dashboard.state import LiveState


class Stage:
    def __init__(
        self,
        live: LiveWorld,
        state: LiveState,
        server: viser.ViserServer,
        scene: SceneView,
        arena_view: ArenaView,
        ism_panel: IsmPanel,
        panels: Panels,
        geom: Geometry,
    ) -> None:
        self.state = state
        self.server = server
        self.scene = scene
        self.arena_view = arena_view
        self.ism_panel = ism_panel
        self.panels = panels
        self.geom = geom  # sizes of the world on screen (a watched run's sensing square may differ)
        self.training = TrainingView(live)
        self.watching: WatchingView | None = None  # the latest watched policy
        self.arena: ArenaPlayView | None = None  # the latest arena
        self.replay: ReplayView | None = None  # the replay on screen, if any
        self.shown: View = self.training
        self.isms: dict[str, np.ndarray] | None = None
        self.isms_decision: int | None = None

    @property
    def live(self) -> LiveWorld:
        """The training world: the trainers' weights run it, the World tab edits it."""
        return self.training.world

    def replace_live(self, world: LiveWorld) -> None:
        """A new training world ("Train from here"); on screen if training was."""
        on_screen = self.shown is self.training
        self.training = TrainingView(world)
        if on_screen:
            self.shown = self.training

    def kept(self) -> list[View]:
        """The views that can come back, the one on screen among them."""
        return [v for v in (self.training, self.watching, self.arena, self.replay) if v is not None]

    # -- switching --------------------------------------------------------------------------
    def show(self, view: View) -> None:
        """Put `view` on screen: its floors shown, the others hidden, the camera over them."""
        was_wide = self.arena_view.shown > 0
        self.shown = view
        self.state.view = view.kind
        self.panels.train_note.content = train_note(view.instead)
        self.geom = view.geometry()
        self.scene.geom = self.arena_view.geom = self.geom
        for floor in self.arena_view.floors:
            floor.geom = self.geom
        wide = view.floor_labels()
        if wide:
            self.scene.visible = False
            self.arena_view.show(wide)
        else:
            self.arena_view.hide()
            self.scene.visible = True
            if was_wide:  # back over one floor
                set_camera(self.server, (self.geom.floor, self.geom.floor), (0.0, 0.0))
        self.isms = None

    # -- one tick -----------------------------------------------------------------------------
    def draw(self, alpha: float = 1.0) -> None:
        """`alpha`: how far the live world is into its next decision (robots glide)."""
        view = self.shown
        floors = view.frames(alpha)
        if view.floor_labels():
            self.arena_view.draw(floors)
            return
        overlay = None
        s = self.state
        if s.overlay and self.isms is not None:
            overlay = self.isms[s.overlay][LAYERS.index(s.overlay_layer)]
        f = floors[0]
        self.scene.draw(f["snap"], f["thickness"], overlay, s.overlay_layer, offline=f.get("offline"))

    def update_isms(self) -> None:
        """The ISM panel: of the world on screen (the arena's or a recording's floor the
        Arena tab names), at the decision on screen."""
        src = self.shown.ism_source(self.state.theatre.arena_ism_floor)
        isms = compute_isms(src.snap, floor=self.geom.floor, grid=self.geom.grid, sensing=self.geom.sensing)
        if src.hub is not None:  # over a lossy network ISM-Shared is what the hub holds
            isms["shared"] = in_panel_order(src.hub["matrix"], src.hub["layers"])
        elif src.shared is not None:
            isms["shared"] = src.shared
        self.isms = isms
        self.isms_decision = src.decision
        self.ism_panel.update(isms, src.hub)

    # -- what the panels say about the scene ----------------------------------------------------
    def show_scene_line(self) -> None:
        t = self.state.theatre
        view = self.shown
        rec = f" · **recording** {t.recording}" if t.recording else ""
        self.panels.scene_bar.show(view.text(rec), t.recording is not None, view.can_record)
        r = view.timeline()
        if r is None:
            self.panels.replay_bar.show(False)
        else:
            self.panels.replay_bar.show(
                True,
                length=r.cursor.length,
                position=r.cursor.position,
                playing=t.replay_playing,
                speed=t.replay_speed,
                info=" vs ".join(f"{i + 1}. {label}" for i, label in enumerate(r.recording.labels)),
            )

    def show_theatre(self, names: dict[str, str]) -> None:
        """The Arena tab and the Runs tab's robots, and the scene line, from the state.
        `names`: catalog key -> policy name."""
        t = self.state.theatre
        self.panels.arena.show_state([names.get(k, k) for k in t.arena], self.shown.arena_labels())
        team = self.shown.own_team()
        if t.robots is None and team is not None:  # none chosen: the field shows the policy's own team
            self.panels.controls.fields.show(self.panels.runs.robots, team)
        self.panels.runs.show_training.visible = self.shown is not self.training
        self.show_scene_line()

    def update_arena_numbers(self) -> None:
        view = self.shown
        self.panels.arena.show_numbers(*(view.arena_numbers() or ([], [], [], 0.95)))
        scores = view.scores()
        if scores is not None:
            self.arena_view.set_scores(scores)
