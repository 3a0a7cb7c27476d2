"""The arena in the scene: two to four floors side by side, each a `FloorView` under a
node of its own (`/arena/<i>`), with the name of the policy that plays it over it and
its score under it. The live world's floor hides while the arena shows, and the camera
moves back over one floor when it ends.

The names and scores are text drawn into small images (Pillow) lying on the floor's
plane: viser's own scene labels (`add_label`) and 3D GUI containers throw in the pinned
viser 1.1.1 client ("its-fine: useFiber must be called within a <FiberProvider />") and
draw nothing, and text in the picture also reads the same in every browser.

Floors are built once, the first time that many are needed, and then only hidden or
shown again: a new arena costs no scene nodes.
"""

from __future__ import annotations

import numpy as np
import viser
from PIL import Image, ImageDraw, ImageFont

from ism_lab.dashboard.scene import FloorView, Geometry, set_camera

MAX_FLOORS = 4
GAP = 0.15  # space between floors, as a fraction of a floor's side


def floor_offsets(n: int, floor: float) -> list[tuple[float, float]]:
    """Centres of `n` floors: in a row for two and three, a 2 x 2 square for four
    (it fits a screen better than a row of four)."""
    if not 1 <= n <= MAX_FLOORS:
        raise ValueError(f"the arena draws 1 to {MAX_FLOORS} floors, not {n}")
    step = floor * (1 + GAP)
    if n == 4:
        return [(-step / 2, step / 2), (step / 2, step / 2), (-step / 2, -step / 2), (step / 2, -step / 2)]
    return [((i - (n - 1) / 2) * step, 0.0) for i in range(n)]


def arena_span(n: int, floor: float) -> tuple[float, float]:
    """(width, depth) of what `n` floors cover, their names and scores included."""
    step = floor * (1 + GAP)
    cols, rows = (2, 2) if n == 4 else (n, 1)
    return (cols - 1) * step + floor, (rows - 1) * step + floor * 1.25


TEXT_PX = (1200, 72)  # a text image's pixels: wide and short, as the floor's width over a line
NAME_COLOR = (20, 20, 30, 255)
SCORE_COLOR = (60, 60, 70, 255)


def text_image(text: str, color=NAME_COLOR, size: int = 54) -> np.ndarray:
    """`text` centred in a transparent RGBA image of TEXT_PX, rows flipped so that it
    reads upright from the top-down camera (an image's first row lies at its -y edge)."""
    img = Image.new("RGBA", TEXT_PX, (0, 0, 0, 0))
    draw = ImageDraw.Draw(img)
    font = _font(size)
    while size > 14 and draw.textlength(text, font=font) > TEXT_PX[0] - 20:
        size -= 4  # a long name: smaller type rather than cut off
        font = _font(size)
    draw.text((TEXT_PX[0] / 2, TEXT_PX[1] / 2), text, fill=color, font=font, anchor="mm")
    return np.ascontiguousarray(np.asarray(img)[::-1])


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # a Pillow without FreeType: its fixed bitmap font
        return ImageFont.load_default()


class _Text:
    """A line of text on the floor's plane, redrawn only when it changes."""

    def __init__(self, scene, name: str, y: float, width: float, color) -> None:
        self.color, self.text = color, ""
        height = width * TEXT_PX[1] / TEXT_PX[0]
        self.handle = scene.add_image(
            name,
            text_image("", color),
            render_width=width,
            render_height=height,
            position=(0.0, y, 0.3),
            format="png",
            cast_shadow=False,
            receive_shadow=False,
        )

    def set(self, text: str) -> None:
        if text != self.text:
            self.text = text
            self.handle.image = text_image(text, self.color)


class ArenaView:
    def __init__(self, server: viser.ViserServer, geom: Geometry) -> None:
        self.server = server
        self.geom = geom
        self.floors: list[FloorView] = []
        self.names: list[_Text] = []
        self.scores: list[_Text] = []
        self.shown = 0  # floors on screen

    def _build(self, n: int) -> None:
        scene = self.server.scene
        while len(self.floors) < n:
            i = len(self.floors)
            floor = FloorView(self.server, self.geom, prefix=f"/arena/{i}")
            h, w = self.geom.floor / 2, self.geom.floor
            self.names.append(_Text(scene, f"/arena/{i}/name", h + 4.5, w, NAME_COLOR))
            self.scores.append(_Text(scene, f"/arena/{i}/score", -h - 4.0, w * 0.8, SCORE_COLOR))
            floor.visible = False
            self.floors.append(floor)

    def show(self, names: list[str]) -> None:
        """Floors for these policies, in this order, and the camera over all of them."""
        n = len(names)
        self._build(n)
        with self.server.atomic():
            for i, (floor, (x, y)) in enumerate(zip(self.floors, floor_offsets(n, self.geom.floor) + [(0, 0)] * 4)):
                on = i < n
                if on:
                    floor.root.position = (float(x), float(y), 0.0)
                    self.names[i].set(names[i])
                    self.scores[i].set("")
                floor.visible = on
        self.shown = n
        set_camera(self.server, arena_span(n, self.geom.floor), (0.0, 0.0))

    def hide(self) -> None:
        with self.server.atomic():
            for floor in self.floors:
                floor.visible = False
        self.shown = 0

    def draw(self, floors: list[dict]) -> None:
        """One frame: per floor, a dict with the keys of `FloorView.draw` (snap,
        thickness, and optionally offline)."""
        with self.server.atomic():  # all floors land in the browser together
            for view, f in zip(self.floors[: self.shown], floors):
                view.draw(f["snap"], f["thickness"], offline=f.get("offline"))

    def set_scores(self, lines: list[str]) -> None:
        for label, text in zip(self.scores[: self.shown], lines):
            label.set(text)

    @property
    def name_texts(self) -> list[str]:
        """The names over the floors on screen (what the pictures say)."""
        return [t.text for t in self.names[: self.shown]]

    @property
    def frames(self) -> int:
        return sum(f.frames for f in self.floors)
