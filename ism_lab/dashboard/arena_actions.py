"""The Arena tab's commands: pick two to four policies, start and stop the arena
(`theatre.arena.Arena`: floors built alike, in lockstep), choose its layout and the
floor the ISM panel shows, and export its results (JSON and Markdown, as a run summary
is exported, into `<runs>/arena/`, and downloaded by the browser).

Every handler runs on the loop thread and refuses bad input
with `UserError` before it changes anything: a new arena is built whole (every player
loaded, every floor made) before it replaces the one on screen.
"""

from __future__ import annotations

import io
import re
import time
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

from ism_lab.dashboard.arena_tab import ARENA_LAYOUTS, ISM_FLOORS
from ism_lab.dashboard.arena_view import MAX_FLOORS
from ism_lab.dashboard.context import Context, Controller
from ism_lab.dashboard.views import ArenaPlayView
from ism_lab.errors import UserError
from ism_lab.theatre import catalog as cat
from ism_lab.theatre.arena import Arena

if TYPE_CHECKING:
    from ism_lab.dashboard.watch_actions import RunsController


def stamp_name(label: str) -> str:
    """`<time>_<label>` as a plain file or folder name."""
    clean = re.sub(r"[^A-Za-z0-9._-]+", "-", label).strip("-.")[:60] or "scene"
    return f"{time.strftime('%Y%m%d-%H%M%S')}_{clean}"


class ArenaController(Controller):
    """The Arena tab (and "Add to arena" of the Runs tab), on the policies the Runs
    tab lists."""

    def __init__(self, ctx: Context, runs: RunsController) -> None:
        super().__init__(ctx)
        self.runs = runs
        self.panels = ctx.panels
        self.runs_root = ctx.runs_root
        self.watch_paths = ctx.watch_paths
        self.download = ctx.download
        self.last_arena_export: Path | None = None

    @property
    def arena(self) -> Arena | None:
        """The latest arena (on screen or not)."""
        return None if self.stage.arena is None else self.stage.arena.arena

    def arena_add(self, client, key: str | None = None) -> None:
        entry = self.runs._entry(key)
        picks = self.state.theatre.arena
        if len(picks) >= MAX_FLOORS:
            raise UserError(f"the arena holds at most {MAX_FLOORS} policies; clear the picks to choose others")
        entry.check_playable()
        picks.append(entry.key)
        self.notify(
            client,
            f"{entry.name} is pick {len(picks)} of the arena"
            + ("" if len(picks) >= 2 else ": add one more, then Start arena (Arena tab)"),
        )

    def arena_clear(self, client) -> None:
        self.state.theatre.arena = []

    def arena_layout(self, client, value) -> None:
        if value not in ARENA_LAYOUTS.values():
            raise UserError(
                f"unknown arena layout {value!r}; use one of "
                f"{', '.join(v for v in ARENA_LAYOUTS.values() if v)} (or none: the policies' own)"
            )
        self.state.theatre.arena_layout = value

    def arena_ism_floor(self, client, value) -> None:
        if value not in ISM_FLOORS.values():
            raise UserError(f"the ISM panel shows floor 1 to {MAX_FLOORS}, not {value!r}")
        self.state.theatre.arena_ism_floor = int(value)

    def arena_start(self, client) -> None:
        """A new arena of the picks, on the world seed and team of the Runs tab."""
        picks = self.state.theatre.arena
        if not 2 <= len(picks) <= MAX_FLOORS:
            raise UserError(
                f"the arena needs two to {MAX_FLOORS} policies, {len(picks)} picked: "
                "pick them in the Runs tab with Add to arena"
            )
        keys = list(picks)
        view = ArenaPlayView(
            self._build_arena(keys), lambda n_robots, seed: self._build_arena(keys, n_robots=n_robots, seed=seed)
        )
        self.stage.arena = view
        self._show(view, client)

    def arena_stop(self, client) -> None:
        if self.stage.arena is None or self.stage.shown is not self.stage.arena:
            return
        self._show(self.stage.watching or self.stage.training, client, "the arena stopped")

    def arena_export(self, client) -> None:
        if self.arena is None:
            raise UserError("no arena yet: start one first (Arena tab)")
        folder = cat.ensure_outside(
            self.runs_root / "arena" / stamp_name(" vs ".join(self.arena.labels)), self.watch_paths
        )
        folder.mkdir(parents=True, exist_ok=True)
        json_path, md_path = self.arena.export(folder, watched=self.watch_paths)
        self.last_arena_export = folder
        self.panels.arena.export_info.content = f"Last export: `{folder}`"
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
            for p in (json_path, md_path):
                z.write(p, f"{folder.name}/{p.name}")
        self.download(client, f"{folder.name}.zip", buf.getvalue())
        self.notify(client, f"Wrote {json_path.name} and {md_path.name} to {folder}", title="Exported")

    # -- helpers ----------------------------------------------------------------------------
    def _build_arena(self, picks: list[str], n_robots: int | None = None, seed: int | None = None) -> Arena:
        t = self.state.theatre
        seed = t.world_seed if seed is None else seed
        players = [self.runs._player(cat.find(self.runs.catalog, key), seed) for key in picks]
        return Arena(players, layout=t.arena_layout, n_robots=n_robots or t.robots, seed=seed)
