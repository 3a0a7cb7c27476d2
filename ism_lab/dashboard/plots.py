"""Live uPlot charts: average reward of every mode on one chart (the paper's Fig. 3,
growing as it trains), packages and trash per episode, and the PPO losses."""

from __future__ import annotations

import numpy as np
import viser
import viser.uplot as uplot

from ism_lab.dashboard.history import History
from ism_lab.dashboard.settings import MODE_LABELS
from ism_lab.methods import METHODS
from ism_lab.drawing.palette import PACKAGE, TRASH

MODE_COLORS = {name: m.colour for name, m in METHODS.items()}  # the report's figures use the same
RESAMPLE = 300  # points per curve on the shared x axis


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#" + "".join(f"{c:02x}" for c in rgb)


def _x_series(label: str = "steps") -> uplot.Series:
    return uplot.Series(label=label)


def _line(label: str, color: str, scale: str = "y") -> uplot.Series:
    return uplot.Series(label=label, stroke=color, width=2, scale=scale, points={"show": False})


def resample(x: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Curve `y(x)` on `grid`, NaN (a gap in uPlot) outside the range it covers, so
    modes trained to different steps share one x axis."""
    out = np.full(len(grid), np.nan)
    if len(x) == 0:
        return out
    inside = (grid >= x[0]) & (grid <= x[-1])
    out[inside] = np.interp(grid[inside], x, y)
    if len(x) == 1:
        out[np.argmin(np.abs(grid - x[0]))] = y[0]
    return out


class Plots:
    def __init__(self, gui: viser.GuiApi, modes: tuple[str, ...]) -> None:
        self.modes = modes
        empty = np.zeros(0)
        axes = (uplot.Axis(label="steps"), uplot.Axis(label="average reward"))
        # the mode on screen's changes (events.jsonl) as points on its curve
        changes = uplot.Series(label="changes", stroke="#555555", width=0, points={"show": True, "size": 9})
        self.reward = gui.add_uplot(
            (empty,) * (2 + len(modes)),
            (_x_series(),) + tuple(_line(MODE_LABELS[m], MODE_COLORS[m]) for m in modes) + (changes,),
            title="Average reward vs steps (Fig. 3)",
            scales={"x": uplot.Scale(time=False)},
            axes=axes,
            aspect=1.4,
        )
        self.items = gui.add_uplot(
            (empty,) * 3,
            (_x_series(), _line("packages", _hex(PACKAGE)), _line("trash cleaned", _hex(TRASH))),
            title="Packages and trash per robot-episode",
            scales={"x": uplot.Scale(time=False)},
            aspect=1.8,
        )
        self.losses = gui.add_uplot(
            (empty,) * 4,
            (
                _x_series(),
                _line("policy loss", "#1f77b4"),
                _line("entropy", "#2ca02c"),
                _line("value loss", "#ff7f0e", scale="v"),
            ),
            title="Losses and entropy",
            scales={"x": uplot.Scale(time=False), "y": uplot.Scale(auto=True), "v": uplot.Scale(auto=True)},
            axes=(uplot.Axis(), uplot.Axis(scale="y"), uplot.Axis(scale="v", side=1, grid={"show": False})),
            aspect=1.8,
        )
        self.updates = 0

    def update(self, history: History, selected: str, changes: list[int] | tuple[int, ...] = ()) -> None:
        """Redraw from the history; `changes`: the steps at which the mode on screen's
        run changed (a point on its curve marks each)."""
        with history.lock:
            curves = {m: history.modes[m].series("avg_reward") for m in self.modes}
            sel = history.modes[selected]
            items = [sel.series(k) for k in ("packages", "trash")]
            losses = [sel.series(k) for k in ("policy_loss", "entropy", "value_loss")]
        top = max((float(x[-1]) for x, _ in curves.values() if len(x)), default=0.0)
        if top > 0:
            grid = np.linspace(0.0, top, RESAMPLE)
            data = (grid,) + tuple(resample(*curves[m], grid) for m in self.modes)
            self.reward.data = data + (change_marks(data[1 + self.modes.index(selected)], grid, changes),)
            self.reward.scales = {"x": _range([grid], pad=False), "y": _range(data[1:])}
        data = _aligned(items)
        self.items.data = data
        self.items.scales = {"x": _range(data[:1], pad=False), "y": _range(data[1:])}
        data = _aligned(losses)
        self.losses.data = data
        self.losses.scales = {"x": _range(data[:1], pad=False), "y": _range(data[1:3]), "v": _range(data[3:])}
        self.updates += 1


def change_marks(curve: np.ndarray, grid: np.ndarray, steps) -> np.ndarray:
    """The curve's value at the grid point nearest each change's step, NaN elsewhere (a
    point per change; a change before the curve starts sits at its first value)."""
    out = np.full(len(grid), np.nan)
    finite = np.flatnonzero(np.isfinite(curve))
    if not len(finite):
        return out
    for step in steps:
        if step > grid[-1]:
            continue
        i = int(np.argmin(np.abs(grid - step)))
        out[i] = curve[i] if np.isfinite(curve[i]) else curve[finite[np.argmin(np.abs(finite - i))]]
    return out


def _range(series, pad: bool = True) -> uplot.Scale:
    """An explicit, rounded range from the finite values.

    Explicit, because uPlot's own auto-ranging goes wrong here: a NaN (how gaps reach
    it) turns a y range into NaN, and a chart created empty never re-ranges its x axis
    when data arrives (viser 1.1.1). Rounded to "nice" steps, because the browser
    rebuilds a chart whenever its scales change: this way that happens only when a
    curve crosses a step, not on every refresh. `pad=False` (steps): start at 0."""
    vals = np.concatenate([np.asarray(v, np.float64).ravel() for v in series]) if len(series) else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return uplot.Scale(time=False, auto=False, range=(0.0, 1.0))
    lo, hi = float(vals.min()), float(vals.max())
    if not pad:
        return uplot.Scale(time=False, auto=False, range=(min(lo, 0.0), _nice(max(hi, 1.0))))
    step = _nice(max(hi - lo, abs(hi) * 0.1, 1e-3) / 4)
    # at least a quarter step of room on each side, so no curve runs along the border
    return uplot.Scale(
        time=False,
        auto=False,
        range=(float(np.floor(lo / step - 0.25) * step), float(np.ceil(hi / step + 0.25) * step)),
    )


def _nice(x: float) -> float:
    """The smallest of 1, 2, 2.5, 5 (times a power of ten) that is >= x."""
    p = 10.0 ** np.floor(np.log10(x))
    return float(next(m * p for m in (1, 2, 2.5, 5, 10) if m * p >= x * (1 - 1e-12)))


def _aligned(series: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...]:
    """Series of one trainer share their steps; align on the first one's x."""
    x = series[0][0]
    ys = []
    for sx, sy in series:
        ys.append(sy if len(sx) == len(x) and np.array_equal(sx, x) else resample(sx, sy, x))
    return (x, *ys)
