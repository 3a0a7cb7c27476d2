"""The ISM panel: the three d x d layers (robots, packages, trash) of ISM-Global and
ISM-Shared as heatmaps, side by side, plus what the shared matrix misses.

The matrices come from `ism_lab.ism` applied to the live world's snapshot, so the
panel shows exactly what the robots of each mode receive. Over an imperfect network
(a hub, `ism_lab/ism/hub.py`) ISM-Shared is instead the matrix the hub holds, and each of
its cells is hatched by the age of the newest news the hub has of it: stale cells are
what lost and late uploads cost.
"""

from __future__ import annotations

import numpy as np
import viser

from ism_lab.drawing.palette import LAYER_COLOURS

LAYERS = ("robots", "packages", "trash")
CELL_PX = 12  # a 10 x 10 layer becomes 120 x 120 px: crisp cells, no browser blur
GAP_PX = 6
AGE_FULL = 20  # decisions (2 s): news this old or older gets the darkest hatching
HATCH = np.array([40.0, 40.0, 40.0])
LEGEND_AGES = (0, 2, 5, 10, AGE_FULL, np.inf)
SHARED_LABEL = "ISM-Shared (what the robots saw)"
HUB_LABEL = "ISM-Shared as the hub holds it (hatched: old news)"


def compute_isms(snap: dict, *, floor: float, grid: int, sensing: float) -> dict[str, np.ndarray]:
    """ISM-Global and ISM-Shared of one snapshot, each (3, grid, grid)."""
    from ism_lab import ism

    robots, pk, tr = snap["robots"], snap["packages"], snap["trash"]
    return {
        "global": np.asarray(ism.ism_global(robots, pk, tr, floor=floor, grid=grid)),
        "shared": np.asarray(ism.ism_shared(robots, snap["headings"], pk, tr, floor=floor, grid=grid, sensing=sensing)),
    }


def in_panel_order(matrix: np.ndarray, layers: list[str]) -> np.ndarray:
    """A matrix whose layers follow the ISM config (`layers`) as the panel's three
    (robots, packages, trash); a layer the config leaves out stays empty."""
    out = np.zeros((len(LAYERS),) + matrix.shape[1:], np.float64)
    for i, name in enumerate(LAYERS):
        if name in layers:
            out[i] = matrix[layers.index(name)]
    return out


def age_alpha(ages: np.ndarray) -> np.ndarray:
    """Per-pixel hatch strength (d*CELL_PX, d*CELL_PX) of one layer, for `ages` (d, d)
    already in display orientation. Fresh news (age 0): none. Older: diagonal stripes,
    darker with age up to AGE_FULL. No held upload covers the cell (inf): a flat light
    grey, "no news" (such a cell is always empty: what the hub counts, an upload saw)."""
    d = ages.shape[0]
    r, c = np.mgrid[0:CELL_PX, 0:CELL_PX]
    stripe = (r + c) % 6 < 2  # 2 px wide: still there when the browser scales the image down
    never = ~np.isfinite(ages)
    old = np.where(never, 0.0, ages)
    strength = np.where(never, 0.22, np.where(old >= 1, 0.3 + 0.6 * np.clip(old / AGE_FULL, 0, 1), 0.0))
    pattern = never[:, :, None, None] | stripe  # (d, d, px, px)
    alpha = strength[:, :, None, None] * pattern
    return alpha.transpose(0, 2, 1, 3).reshape(d * CELL_PX, d * CELL_PX)


def heatmap_strip(
    layers: np.ndarray, scale: np.ndarray, *, missing: np.ndarray | None = None, ages: np.ndarray | None = None
) -> np.ndarray:
    """Three layers side by side as one RGB image. Each layer is tinted in its scene
    colour, white = 0 and full colour = `scale[k]`; cells in `missing` get a dark
    border (present in the world, absent from the shared matrix); with `ages` (d, d,
    decisions) every layer's cells are hatched by age (`age_alpha`). Drawn on a
    display-oriented grid: x to the right, y up, like the top-down camera."""
    k, d, _ = layers.shape
    side = d * CELL_PX
    img = np.full((side, k * side + (k - 1) * GAP_PX, 3), 255, np.uint8)
    for i in range(k):
        base = np.array(LAYER_COLOURS[LAYERS[i]], np.float64)
        level = np.clip(layers[i] / max(float(scale[i]), 1.0), 0.0, 1.0)
        rgb = 255 - (255 - base)[None, None, :] * level[..., None]  # [x, y, 3]
        # rows of an image run top to bottom: put y up by flipping, x along columns
        cells = np.transpose(rgb, (1, 0, 2))[::-1]
        block = np.kron(cells, np.ones((CELL_PX, CELL_PX, 1))).astype(np.uint8)
        # thin cell lines keep counts of neighbouring cells apart
        block[::CELL_PX, :, :] = 215
        block[:, ::CELL_PX, :] = 215
        if ages is not None:
            a = age_alpha(np.transpose(ages, (1, 0))[::-1])[..., None]
            block = (block * (1 - a) + HATCH * a).astype(np.uint8)
        if missing is not None:
            m = np.transpose(missing[i], (1, 0))[::-1]
            for r, c in np.argwhere(m):
                y0, x0 = r * CELL_PX, c * CELL_PX
                block[y0 : y0 + CELL_PX, x0 : x0 + 2] = 20
                block[y0 : y0 + CELL_PX, x0 + CELL_PX - 2 : x0 + CELL_PX] = 20
                block[y0 : y0 + 2, x0 : x0 + CELL_PX] = 20
                block[y0 + CELL_PX - 2 : y0 + CELL_PX, x0 : x0 + CELL_PX] = 20
        x = i * (side + GAP_PX)
        img[:, x : x + side] = block
    return img


def age_legend() -> np.ndarray:
    """Blank cells hatched for the ages of LEGEND_AGES, left to right."""
    n = len(LEGEND_AGES)
    img = np.full((CELL_PX * 2, n * CELL_PX * 2 + (n - 1) * GAP_PX, 3), 255, np.uint8)
    for k, age in enumerate(LEGEND_AGES):
        cell = np.full((CELL_PX, CELL_PX, 3), 255.0)
        a = age_alpha(np.array([[age]], float))[..., None]
        cell = np.kron(cell * (1 - a) + HATCH * a, np.ones((2, 2, 1)))
        cell[[0, -1], :], cell[:, [0, -1]] = 215, 215
        x = k * (CELL_PX * 2 + GAP_PX)
        img[:, x : x + CELL_PX * 2] = cell.astype(np.uint8)
    return img


def hub_markdown(hub: dict) -> str:
    ages = hub["ages"]
    seen = np.isfinite(ages)
    fresh = (
        f"the newest news of a covered cell is {ages[seen].min():.0f} to {ages[seen].max():.0f} decisions old"
        if seen.any()
        else "no held upload covers any cell yet"
    )
    return (
        f"**Hub**: holds uploads of {hub['held']} of {hub['robots']} robots; {fresh}; "
        f"{int((~seen).sum())} of {ages.size} cells not covered."
    )


class IsmPanel:
    """GUI images, built once in the ISM tab; `update` replaces their pixels."""

    def __init__(self, gui: viser.GuiApi, grid: int) -> None:
        blank = heatmap_strip(np.zeros((3, grid, grid)), np.ones(3))
        gui.add_markdown(
            "Layers left to right: **robots**, **packages**, **trash**. x to the right, y up (as the camera)."
        )
        self.global_img = gui.add_image(blank, label="ISM-Global (everything in the world)", format="png")
        self.shared_img = gui.add_image(blank, label=SHARED_LABEL, format="png")
        self.legend_img = gui.add_image(
            age_legend(),
            format="png",
            visible=False,
            label="Age of the hub's news of a cell: 0, 2, 5, 10, 20+ decisions (0.1 s each); grey: no news",
        )
        self.missed_img = gui.add_image(blank, label="Missed by ISM-Shared (global - shared)", format="png")
        self.summary = gui.add_markdown("")
        self.updates = 0
        self.last_hub: dict | None = None  # what the latest update showed, for tests

    def update(self, isms: dict[str, np.ndarray], hub: dict | None = None) -> None:
        """`hub`: `LiveWorld.hub_view()`, whose matrix is then the ISM-Shared shown
        (`isms["shared"]` should be it already, as the floor overlay uses that)."""
        g, s = isms["global"], isms["shared"]
        scale = np.maximum(g.reshape(3, -1).max(axis=1), 1.0)  # one scale for both, per layer
        missed = np.clip(g - s, 0, None)
        self.global_img.image = heatmap_strip(g, scale)
        self.shared_img.image = heatmap_strip(s, scale, ages=None if hub is None else hub["ages"])
        self.missed_img.image = heatmap_strip(missed, scale, missing=missed > 0)
        label = SHARED_LABEL if hub is None else HUB_LABEL
        if self.shared_img.label != label:
            self.shared_img.label = label
        if self.legend_img.visible != (hub is not None):
            self.legend_img.visible = hub is not None
        tot_g, tot_s = g.reshape(3, -1).sum(axis=1), s.reshape(3, -1).sum(axis=1)
        self.summary.content = (
            "| layer | global | shared | missed |\n| --- | --- | --- | --- |\n"
            + "\n".join(
                f"| {name} | {tot_g[i]:.0f} | {tot_s[i]:.0f} | {tot_g[i] - tot_s[i]:.0f} |"
                for i, name in enumerate(LAYERS)
            )
            + ("" if hub is None else "\n\n" + hub_markdown(hub))
        )
        self.last_hub = hub
        self.updates += 1
