"""`render()` for the environment API (the PettingZoo parallel and AEC envs, the TorchRL
env): world e's current decision as the theatre draws it (`ism_lab/drawing/frames.py`),
the floor seen from above with its walls, robots, sensing squares, items and beams, and a
caption with the episode, the decision and the team's running score.

    render_mode="rgb_array"  render() returns the picture, (H, W, 3) uint8, H and W even
                             (what Gymnasium's and PettingZoo's video wrappers and
                             BenchMARL's evaluation videos take)
    render_mode="human"      render() shows it in a matplotlib window and returns None;
                             where there is no screen (matplotlib's backend is not
                             interactive, e.g. Agg on a server) it warns once and shows
                             nothing
    render_mode=None         render() says that no mode was chosen
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from ism_lab.drawing.frames import FloorScene, Painter, caption
from ism_lab.errors import UserError

RENDER_MODES = ("rgb_array", "human")
RENDER_FPS = 10  # decisions per second of a video: the theatre's default (ism-lab render --fps)
FLOOR_PX = 480  # the theatre's default picture of one floor
_NO_SCREEN = {"agg", "pdf", "ps", "svg", "pgf", "cairo", "template"}  # matplotlib's non-interactive backends


def check_render_mode(mode: str | None) -> str | None:
    if mode is not None and mode not in RENDER_MODES:
        raise UserError(f"unknown render_mode {mode!r}; use one of: {', '.join(RENDER_MODES)} (or None)")
    return mode


class FloorRenderer:
    """Draws world `e` of a BatchEnv for one render mode. The painter (the floor and its
    walls drawn once) is kept while the layout and the world's sizes stay the same."""

    def __init__(self, mode: str | None, label: str = "", floor_px: int = FLOOR_PX):
        self.mode = check_render_mode(mode)
        self.label, self.floor_px = label, int(floor_px)
        self._painter: Painter | None = None
        self._painted_for: tuple | None = None
        self._window: Any = None  # human mode: (figure, image) once shown
        self._no_screen = False

    def picture(self, env, e: int = 0, episode: int = 1) -> np.ndarray:
        """World e now, (H, W, 3) uint8."""
        key = (id(env.layout), env.world_cfg.floor, env.world_cfg.robot_size, env.world_cfg.sensing.size)
        if self._painter is None or key != self._painted_for:
            label = self.label or f"{env.layout.name}, {env.method.label}"
            self._painter = Painter([FloorScene.of_env(env, label)], floor_px=self.floor_px)
            self._painted_for = key
        state = env.snapshot(e)
        st = env.world.robots.stats
        state["caption"] = caption(
            episode,
            state["step"],
            float(st["reward"][e].sum()),
            float(st["packages"][e].sum()),
            float(st["trash_cleaned"][e].sum()),
        )
        return self._painter.paint([state])

    def render(self, env, e: int = 0, episode: int = 1) -> np.ndarray | None:
        if self.mode is None:
            warnings.warn(
                "render() was called without a render_mode: make the env with render_mode='rgb_array' (or 'human')",
                stacklevel=3,
            )
            return None
        frame = self.picture(env, e, episode)
        if self.mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def _show(self, frame: np.ndarray) -> None:
        import matplotlib

        if self._no_screen or matplotlib.get_backend().lower() in _NO_SCREEN:
            if not self._no_screen:
                warnings.warn(
                    f"render_mode='human': no screen here (matplotlib's backend is "
                    f"{matplotlib.get_backend()}), so nothing is shown; use render_mode='rgb_array' "
                    "for the pictures",
                    stacklevel=4,
                )
            self._no_screen = True
            return
        import matplotlib.pyplot as plt

        if self._window is None or not plt.fignum_exists(self._window[0].number):
            fig, ax = plt.subplots(num="ISM Lab")
            ax.set_axis_off()
            self._window = (fig, ax.imshow(frame))
        else:
            self._window[1].set_data(frame)
        plt.pause(1 / RENDER_FPS)

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
