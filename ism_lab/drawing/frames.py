"""Top-down pictures of floors as RGB arrays, drawn with Pillow's ImageDraw from snapshot
dicts (`BatchEnv.snapshot`, `Recording.frame`, `Arena.snapshots`): walls, a changing
layout's doors (closed: in the door's colour; open: a faint dashed line; `doors.py`),
robots as rotated squares with a heading stripe (grey while frozen), their rotated
sensing squares, packages, trash, laser beams as far as they went, each floor's label
and a caption (its running score) over it, and on request the ISM layers beside it as
small heatmaps.

Several floors are drawn side by side in one picture. The static part of each floor
(floor, walls and doors) is drawn once and copied for every frame, so a frame costs a
few milliseconds; a snapshot whose walls or doors differ (a door that opened or closed,
a moving wall) redraws it once. The picture's width and height are even (what yuv420p
video needs), and every flat colour drawn is in `PALETTE`, the GIF's palette, so a GIF
keeps them exactly (the soft edges of text go to the nearest of them, doors' colours
aside).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ism_lab.drawing.doors import NO_DOORS, dashes, doors_of, without_closed_doors
from ism_lab.drawing.palette import (
    DOOR,
    DOOR_OPEN,
    FLOOR,
    FROZEN,
    HEADING,
    LASER,
    LAYER_COLOURS,
    PACKAGE,
    ROBOT,
    TRASH,
    WALL,
)

# the world's things in the dashboard's colours (palette.py); the rest is the pictures' own
BACKGROUND = (250, 250, 250)
SENSING = (150, 180, 235)  # a pale outline: in full blue, every robot's square crowds a small picture
TEXT = (30, 30, 30)
MUTED = (110, 110, 110)
HEAT_EMPTY = (255, 255, 255)
HEAT_LEVELS = 4  # 0, 1, 2, 3, 4+ items in a cell: one flat colour each


def heat_colour(layer: str, level: int) -> tuple[int, int, int]:
    """The colour of `level` (0..HEAT_LEVELS) on a layer's scale: white for nothing, then
    from a clear tint (one item) to the layer's full colour."""
    c = LAYER_COLOURS.get(layer, TEXT)
    level = min(level, HEAT_LEVELS)
    t = 0.0 if level <= 0 else 0.35 + 0.65 * (level - 1) / max(HEAT_LEVELS - 1, 1)
    r, g, b = (int(round(255 + (x - 255) * t)) for x in c)
    return r, g, b


PALETTE = [BACKGROUND, FLOOR, WALL, ROBOT, FROZEN, HEADING, SENSING, PACKAGE, TRASH, LASER, TEXT, MUTED, (0, 0, 0)]
PALETTE += [heat_colour(layer, k) for layer in LAYER_COLOURS for k in range(HEAT_LEVELS + 1)]
# The doors' colours come last and take only the pixels drawn in them exactly (a GIF maps
# every other pixel to the nearest of the colours above, as it did before doors were
# drawn, so the soft edges of text come out the same in a film of a fixed layout).
EXACT_ONLY = [DOOR, DOOR_OPEN]
PALETTE += EXACT_ONLY


@dataclass(frozen=True)
class FloorScene:
    """What stays the same on a floor while it plays: its geometry and label."""

    label: str
    floor: float
    thickness: float
    walls: np.ndarray  # (W, 2, 2) wall centre lines, the outer four included
    robot_size: float = 2.0
    item_radius: float = 0.75
    sensing_size: float = 20.0
    ism_layers: tuple = ("robots", "packages", "trash")
    doors: np.ndarray = field(default_factory=lambda: NO_DOORS)  # (D, 2, 2) a changing layout's doors
    doors_closed: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (D,) which are closed

    @classmethod
    def of_env(cls, env, label: str) -> "FloorScene":
        w = env.world_cfg
        return cls(
            label,
            float(w.floor),
            float(env.layout.thickness),
            np.asarray(env.layout.walls, float),
            float(w.robot_size),
            float(w.item_radius),
            float(w.sensing.size),
            tuple(env.ism_cfg.layers),
            np.asarray(env.layout.doors, float),
            np.asarray(env.layout.doors_closed, bool),
        )

    @classmethod
    def of_meta(cls, meta: dict, walls: np.ndarray) -> "FloorScene":
        """From a recording's floor metadata (`recording.floor_meta`)."""
        return cls(
            meta["label"],
            meta["floor"],
            meta["thickness"],
            np.asarray(walls, float),
            meta["robot_size"],
            meta["item_radius"],
            meta["sensing_size"],
            tuple(meta["ism_layers"]),
        )


def caption(
    episode: int, decision: int, score: float, packages: float, trash: float, total: float | None = None
) -> str:
    text = f"episode {episode}, decision {decision}: score {score:.1f}, packages {packages:.0f}, trash {trash:.0f}"
    return text if total is None else f"{text}; total {total:.1f}"


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # a Pillow without FreeType: its fixed bitmap font
        return ImageFont.load_default()


def _even(n: float) -> int:
    n = int(math.ceil(n))
    return n + (n % 2)


class Painter:
    """Draws one picture of every floor per call: `paint(states) -> (H, W, 3) uint8`.
    `states[k]` is floor k's snapshot dict, with optional `caption` (a line of text
    under the label) and `ism` (L, d, d) counts to draw beside the floor."""

    HEADER = 40  # px above each floor: the label, then the caption
    GAP = 12  # px between floors and around the picture
    HEAT_TITLE = 16  # px above each ISM layer: its name

    def __init__(self, scenes: list[FloorScene], *, ism: bool = False, floor_px: int = 480):
        if not scenes:
            raise ValueError("nothing to draw: no floors")
        self.scenes, self.ism, self.floor_px = list(scenes), bool(ism), int(floor_px)
        self.title_font, self.text_font, self.small_font = _font(15), _font(12), _font(10)
        n_layers = max(len(s.ism_layers) for s in self.scenes)
        self.heat_px = (self.floor_px - n_layers * self.HEAT_TITLE) // n_layers if self.ism else 0
        self.column_w = self.floor_px + (self.heat_px + self.GAP if self.ism else 0)
        self.width = _even(self.GAP + len(scenes) * (self.column_w + self.GAP))
        self.height = _even(self.GAP + self.HEADER + self.floor_px + self.GAP)
        self.origins = [(self.GAP + k * (self.column_w + self.GAP), self.GAP + self.HEADER) for k in range(len(scenes))]
        self.background = self._background()
        self.floors = [self._floor_picture(k) for k in range(len(self.scenes))]
        # the walls and doors each floor's picture shows: a state whose walls or doors
        # differ (a door that closed, a wall that moved) redraws that floor's picture
        # once, then reuses it
        self._drawn = [_layout_key(s.walls, s.doors, s.doors_closed) for s in self.scenes]

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels, both even."""
        return self.width, self.height

    # ----- coordinates ----------------------------------------------------------------------
    def _span(self, k: int) -> float:
        """World units across floor k's picture: the floor out to the outer walls' surface."""
        s = self.scenes[k]
        return s.floor + s.thickness

    def _scale(self, k: int) -> float:
        return self.floor_px / self._span(k)

    def _to_px(self, k: int, xy: np.ndarray) -> np.ndarray:
        """World points (..., 2) of floor k to pixels of its own picture (y up on the
        floor, down in the image)."""
        half, scale = self._span(k) / 2, self._scale(k)
        xy = np.asarray(xy, dtype=np.float64)
        return np.stack([(xy[..., 0] + half) * scale, (half - xy[..., 1]) * scale], axis=-1)

    # ----- the static part -------------------------------------------------------------------
    def _background(self) -> Image.Image:
        """The picture without the floors: the ISM panels' titles."""
        im = Image.new("RGB", self.size, BACKGROUND)
        d = ImageDraw.Draw(im)
        if self.ism:
            for k, s in enumerate(self.scenes):
                for j, layer in enumerate(s.ism_layers):
                    x, y = self._heat_origin(k, j)
                    d.text((x, y - self.HEAT_TITLE), f"ISM {layer}", fill=MUTED, font=self.small_font)
        return im

    def _floor_picture(
        self, k: int, walls: np.ndarray | None = None, doors: np.ndarray | None = None, closed: np.ndarray | None = None
    ) -> Image.Image:
        """Floor k with its walls and doors (the scene's, or these), drawn once; every
        frame draws on a copy (which also keeps what reaches past the walls, a sensing
        square, inside the floor). The doors go first, so the walls beside a door cover
        its ends: a closed door is a wall in the door's colour, an open one a dashed
        line along its segment, in a colour faint on the floor."""
        s = self.scenes[k]
        walls = s.walls if walls is None else walls
        if doors is None:
            doors, closed = s.doors, s.doors_closed
        closed = np.zeros(len(doors), bool) if closed is None else closed
        im = Image.new("RGB", (self.floor_px, self.floor_px), FLOOR)
        d = ImageDraw.Draw(im)
        for (a, b), shut in zip(np.asarray(doors, float).reshape(-1, 2, 2), np.asarray(closed, bool)):
            if shut:
                self._bar(d, k, a, b, DOOR)
            else:
                width = max(2, int(round(s.thickness * self._scale(k) / 2)))
                for dash in self._to_px(k, dashes(a, b, 1.5 * s.thickness)):
                    d.line([tuple(dash[0]), tuple(dash[1])], fill=DOOR_OPEN, width=width)
        for a, b in without_closed_doors(walls, doors, closed):
            self._bar(d, k, a, b, WALL)
        return im

    def _bar(self, d: ImageDraw.ImageDraw, k: int, a: np.ndarray, b: np.ndarray, colour) -> None:
        """A wall's footprint on floor k: the segment a-b, the wall's thickness wide and
        half of it longer at each end (so that walls meeting at a corner close it)."""
        half = self.scenes[k].thickness / 2
        u = b - a
        length = float(np.hypot(*u))
        if length < 1e-9:
            return
        u = u / length
        n = np.array([-u[1], u[0]]) * half
        ends = np.array([a - u * half + n, b + u * half + n, b + u * half - n, a - u * half - n])
        d.polygon([tuple(p) for p in self._to_px(k, ends)], fill=colour)

    def _follow_layout(self, k: int, st: dict) -> None:
        """Floor k's picture shows the walls and doors of state `st` (its snapshot's)
        from now on; a state without walls keeps what is drawn."""
        if st.get("walls") is None:
            return
        walls = np.asarray(st["walls"], float)
        doors, closed = doors_of(st)
        key = _layout_key(walls, doors, closed)
        if key != self._drawn[k]:
            self.floors[k] = self._floor_picture(k, walls, doors, closed)
            self._drawn[k] = key

    def _heat_origin(self, k: int, j: int) -> tuple[int, int]:
        ox, oy = self.origins[k]
        return ox + self.floor_px + self.GAP, oy + j * (self.heat_px + self.HEAT_TITLE) + self.HEAT_TITLE

    # ----- one frame --------------------------------------------------------------------------
    def paint(self, states: list[dict]) -> np.ndarray:
        if len(states) != len(self.scenes):
            raise ValueError(f"{len(states)} states for {len(self.scenes)} floors")
        im = self.background.copy()
        d = ImageDraw.Draw(im)
        for k, st in enumerate(states):
            self._follow_layout(k, st)
            floor = self.floors[k].copy()
            self._floor(ImageDraw.Draw(floor), k, st)
            ox, oy = self.origins[k]
            im.paste(floor, (ox, oy))
            label, font = self._fit(d, self.scenes[k].label, self.title_font)
            d.text((ox, oy - self.HEADER), label, fill=TEXT, font=font)
            if st.get("caption"):
                caption, font = self._fit(d, st["caption"], self.text_font)
                d.text((ox, oy - self.HEADER + 20), caption, fill=MUTED, font=font)
            if self.ism:
                self._heatmaps(im, d, k, st.get("ism"))
        return np.asarray(im)

    def _fit(self, d: ImageDraw.ImageDraw, text: str, font) -> tuple[str, Any]:
        """(text, font) that fit a floor's column, so that floors side by side never write
        over each other: the font, else the small font, else the text cut short with '…'."""
        for f in (font, self.small_font):
            if d.textlength(text, font=f) <= self.column_w:
                return text, f
        while len(text) > 1 and d.textlength(text + "…", font=self.small_font) > self.column_w:
            text = text[:-1]
        return text.rstrip() + "…", self.small_font

    def _floor(self, d: ImageDraw.ImageDraw, k: int, st: dict) -> None:
        s, scale = self.scenes[k], self._scale(k)
        robots = np.asarray(st["robots"], float).reshape(-1, 2)
        headings = np.asarray(st["headings"], float).reshape(-1)
        frozen = np.asarray(st.get("frozen", np.zeros(len(robots), bool)), bool).reshape(-1)
        lasers = np.asarray(st.get("lasers", np.zeros(len(robots), bool)), bool).reshape(-1)
        lengths = np.asarray(st.get("laser_lengths", np.zeros(len(robots))), float).reshape(-1)
        fwd = np.stack([np.cos(headings), np.sin(headings)], axis=-1)
        left = np.stack([-fwd[:, 1], fwd[:, 0]], axis=-1)
        corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], float)

        def square(side):  # (N, 4, 2) corners of each robot's rotated square of `side`
            h = side / 2
            return robots[:, None] + h * (corners[None, :, :1] * fwd[:, None] + corners[None, :, 1:] * left[:, None])

        for poly in self._to_px(k, square(s.sensing_size)):
            d.polygon([tuple(p) for p in poly], outline=SENSING)
        r = max(2.0, s.item_radius * scale)
        for kind, colour in (("packages", PACKAGE), ("trash", TRASH)):
            for x, y in self._to_px(k, np.asarray(st.get(kind, np.zeros((0, 2))), float).reshape(-1, 2)):
                d.ellipse([x - r, y - r, x + r, y + r], fill=colour)
        half = s.robot_size / 2
        for j in np.flatnonzero(lasers & (lengths > 0)):
            start = robots[j] + fwd[j] * half
            a, b = self._to_px(k, np.array([start, start + fwd[j] * lengths[j]]))
            d.line([tuple(a), tuple(b)], fill=LASER, width=3)
        for i, poly in enumerate(self._to_px(k, square(s.robot_size))):
            d.polygon([tuple(p) for p in poly], fill=FROZEN if frozen[i] else ROBOT)
            # the heading: a stripe from the centre to the middle of the front side
            a, b = self._to_px(k, np.array([robots[i], robots[i] + fwd[i] * half]))
            d.line([tuple(a), tuple(b)], fill=HEADING, width=max(1, int(scale * s.robot_size / 5)))

    def _heatmaps(self, im: Image.Image, d: ImageDraw.ImageDraw, k: int, ism) -> None:
        layers = self.scenes[k].ism_layers
        if ism is None:
            for j in range(len(layers)):
                x, y = self._heat_origin(k, j)
                d.text((x, y + 4), "no ISM", fill=MUTED, font=self.small_font)
            return
        ism = np.asarray(ism)
        g = ism.shape[-1]
        cell = self.heat_px / g
        for j, layer in enumerate(layers):
            x0, y0 = self._heat_origin(k, j)
            counts = ism[j]
            levels = np.clip(np.ceil(counts), 0, HEAT_LEVELS).astype(np.int64)
            # the ISM's rows are x cells and its columns y cells: transpose, then y up
            lut = np.array([heat_colour(layer, v) for v in range(HEAT_LEVELS + 1)], np.uint8)
            tile = Image.fromarray(lut[levels.T[::-1]]).resize((self.heat_px, self.heat_px), Image.Resampling.NEAREST)
            im.paste(tile, (x0, y0))
            d.rectangle([x0 - 1, y0 - 1, x0 + self.heat_px, y0 + self.heat_px], outline=MUTED)
            if cell >= 12:
                for cx, cy in zip(*np.nonzero(counts > 0)):
                    c = counts[cx, cy]
                    d.text(
                        (x0 + cx * cell + 2, y0 + (g - 1 - cy) * cell + 1),
                        f"{int(c)}" if c == int(c) else f"{c:.1f}",
                        fill=TEXT,
                        font=self.small_font,
                    )


def _layout_key(walls, doors, closed) -> bytes:
    """What a floor's static picture depends on: its walls and its doors, each open or not."""
    return b"".join(
        (
            np.asarray(walls, float).tobytes(),
            b"|",
            np.asarray(doors, float).tobytes(),
            b"|",
            np.asarray(closed, bool).tobytes(),
        )
    )
