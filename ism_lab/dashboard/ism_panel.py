"""The ISM panel: the three d x d layers (robots, packages, trash) of ISM-Global and
ISM-Shared as heatmaps, side by side, plus what the shared matrix misses.

The matrices come from `ism_lab.ism` applied to the live world's snapshot, so the
panel shows exactly what the robots of each mode receive.
"""

from __future__ import annotations

import numpy as np
import viser

from ism_lab.dashboard.scene import LAYER_COLORS

LAYERS = ("robots", "packages", "trash")
CELL_PX = 12  # a 10 x 10 layer becomes 120 x 120 px: crisp cells, no browser blur
GAP_PX = 6


def compute_isms(snap: dict, *, floor: float, grid: int, sensing: float) -> dict[str, np.ndarray]:
    """ISM-Global and ISM-Shared of one snapshot, each (3, grid, grid)."""
    from ism_lab import ism

    robots, pk, tr = snap["robots"], snap["packages"], snap["trash"]
    return {
        "global": np.asarray(ism.ism_global(robots, pk, tr, floor=floor, grid=grid)),
        "shared": np.asarray(ism.ism_shared(robots, snap["headings"], pk, tr, floor=floor, grid=grid,
                                            sensing=sensing)),
    }


def heatmap_strip(layers: np.ndarray, scale: np.ndarray, *, missing: np.ndarray | None = None) -> np.ndarray:
    """Three layers side by side as one RGB image. Each layer is tinted in its scene
    colour, white = 0 and full colour = `scale[k]`; cells in `missing` get a dark
    border (present in the world, absent from the shared matrix). Drawn on a
    display-oriented grid: x to the right, y up, like the top-down camera."""
    k, d, _ = layers.shape
    side = d * CELL_PX
    img = np.full((side, k * side + (k - 1) * GAP_PX, 3), 255, np.uint8)
    for i in range(k):
        base = np.array(LAYER_COLORS[LAYERS[i]], np.float64)
        level = np.clip(layers[i] / max(float(scale[i]), 1.0), 0.0, 1.0)
        rgb = 255 - (255 - base)[None, None, :] * level[..., None]  # [x, y, 3]
        # rows of an image run top to bottom: put y up by flipping, x along columns
        cells = np.transpose(rgb, (1, 0, 2))[::-1]
        block = np.kron(cells, np.ones((CELL_PX, CELL_PX, 1))).astype(np.uint8)
        # thin cell lines keep counts of neighbouring cells apart
        block[::CELL_PX, :, :] = 215
        block[:, ::CELL_PX, :] = 215
        if missing is not None:
            m = np.transpose(missing[i], (1, 0))[::-1]
            for r, c in np.argwhere(m):
                y0, x0 = r * CELL_PX, c * CELL_PX
                block[y0:y0 + CELL_PX, x0:x0 + 2] = 20
                block[y0:y0 + CELL_PX, x0 + CELL_PX - 2:x0 + CELL_PX] = 20
                block[y0:y0 + 2, x0:x0 + CELL_PX] = 20
                block[y0 + CELL_PX - 2:y0 + CELL_PX, x0:x0 + CELL_PX] = 20
        x = i * (side + GAP_PX)
        img[:, x:x + side] = block
    return img


class IsmPanel:
    """GUI images, built once in the ISM tab; `update` replaces their pixels."""

    def __init__(self, gui: viser.GuiApi, grid: int) -> None:
        blank = heatmap_strip(np.zeros((3, grid, grid)), np.ones(3))
        gui.add_markdown("Layers left to right: **robots**, **packages**, **trash**. "
                         "x to the right, y up (as the camera).")
        self.global_img = gui.add_image(blank, label="ISM-Global (everything in the world)", format="png")
        self.shared_img = gui.add_image(blank, label="ISM-Shared (what the robots saw)", format="png")
        self.missed_img = gui.add_image(blank, label="Missed by ISM-Shared (global - shared)", format="png")
        self.summary = gui.add_markdown("")
        self.updates = 0

    def update(self, isms: dict[str, np.ndarray]) -> None:
        g, s = isms["global"], isms["shared"]
        scale = np.maximum(g.reshape(3, -1).max(axis=1), 1.0)  # one scale for both, per layer
        missed = np.clip(g - s, 0, None)
        self.global_img.image = heatmap_strip(g, scale)
        self.shared_img.image = heatmap_strip(s, scale)
        self.missed_img.image = heatmap_strip(missed, scale, missing=missed > 0)
        tot_g, tot_s = g.reshape(3, -1).sum(axis=1), s.reshape(3, -1).sum(axis=1)
        self.summary.content = (
            "| layer | global | shared | missed |\n| --- | --- | --- | --- |\n"
            + "\n".join(f"| {name} | {tot_g[i]:.0f} | {tot_s[i]:.0f} | {tot_g[i] - tot_s[i]:.0f} |"
                        for i, name in enumerate(LAYERS)))
        self.updates += 1
