"""The Arena tab's commands: pick two to four policies, start and stop the arena
(`theatre.arena.Arena`: floors built alike, in lockstep), choose its layout and the
floor the ISM panel shows, and export its results (JSON and Markdown, as a run summary
is exported, into `<runs>/arena/`, and downloaded by the browser).

Mixed into `Dashboard`; every handler runs on the loop thread and refuses bad input
with `UserError` before it changes anything: a new arena is built whole (every player
loaded, every floor made) before it replaces the one on screen.
"""

from __future__ import annotations

import io
import re
import time
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from ism_lab.dashboard.arena_tab import ARENA_LAYOUTS, ISM_FLOORS
from ism_lab.dashboard.arena_view import MAX_FLOORS
from ism_lab.dashboard.views import ArenaPlayView
from ism_lab.errors import UserError
from ism_lab.theatre import catalog as cat
from ism_lab.theatre.arena import Arena

if TYPE_CHECKING:
    import viser

    from ism_lab.dashboard.stage import Stage
    from ism_lab.dashboard.state import LiveState
    from ism_lab.theatre.catalog import PolicyEntry
    from ism_lab.theatre.players import Player


def stamp_name(label: str) -> str:
    """`<time>_<label>` as a plain file or folder name."""
    clean = re.sub(r"[^A-Za-z0-9._-]+", "-", label).strip("-.")[:60] or "scene"
    return f"{time.strftime('%Y%m%d-%H%M%S')}_{clean}"


class ArenaActions:
    """Its public methods are exactly the Arena tab's command handlers (and "Add to
    arena" of the Runs tab); they run on the loop thread only."""

    state: LiveState
    arena: Arena | None
    stage: Stage
    catalog: list[PolicyEntry]
    runs_root: Path
    watch_paths: list[Path]
    server: viser.ViserServer
    notify: Callable[..., None]
    _entry: Callable[..., PolicyEntry]
    _player: Callable[..., Player]
    _set_view: Callable[..., None]
    _stop_recording: Callable[..., None]

    def arena_add(self, client, key: str | None = None) -> None:
        entry = self._entry(key)
        picks = self.state.theatre.arena
        if len(picks) >= MAX_FLOORS:
            raise UserError(f"the arena holds at most {MAX_FLOORS} policies; clear the picks to choose others")
        if entry.problem is not None:
            raise UserError(f"{entry.name} cannot be played: {entry.problem}")
        picks.append(entry.key)
        self.notify(client, f"{entry.name} is pick {len(picks)} of the arena"
                            + ("" if len(picks) >= 2 else ": add one more, then Start arena (Arena tab)"))

    def arena_clear(self, client) -> None:
        self.state.theatre.arena = []

    def arena_layout(self, client, value) -> None:
        if value not in ARENA_LAYOUTS.values():
            raise UserError(f"unknown arena layout {value!r}; use one of "
                            f"{', '.join(v for v in ARENA_LAYOUTS.values() if v)} (or none: the policies' own)")
        self.state.theatre.arena_layout = value

    def arena_ism_floor(self, client, value) -> None:
        if value not in ISM_FLOORS.values():
            raise UserError(f"the ISM panel shows floor 1 to {MAX_FLOORS}, not {value!r}")
        self.state.theatre.arena_ism_floor = int(value)

    def arena_start(self, client) -> None:
        """A new arena of the picks, on the world seed and team of the Runs tab."""
        picks = self.state.theatre.arena
        if not 2 <= len(picks) <= MAX_FLOORS:
            raise UserError(f"the arena needs two to {MAX_FLOORS} policies, {len(picks)} picked: "
                            "pick them in the Runs tab with Add to arena")
        keys = list(picks)
        view = ArenaPlayView(self._build_arena(keys),
                             lambda n_robots, seed: self._build_arena(keys, n_robots=n_robots, seed=seed))
        self._stop_recording(client, "the scene changed")
        self.stage.arena = view
        self._set_view(view)

    def arena_stop(self, client) -> None:
        if self.stage.arena is None or self.stage.shown is not self.stage.arena:
            return
        self._stop_recording(client, "the arena stopped")
        self._set_view(self.stage.watching or self.stage.training)

    def arena_export(self, client) -> None:
        if self.arena is None:
            raise UserError("no arena yet: start one first (Arena tab)")
        folder = cat.ensure_outside(self.runs_root / "arena" / stamp_name(" vs ".join(self.arena.labels)),
                                    self.watch_paths)
        folder.mkdir(parents=True, exist_ok=True)
        json_path, md_path = self.arena.export(folder, watched=self.watch_paths)
        self.last_arena_export = folder
        self.panels.arena.export_info.content = f"Last export: `{folder}`"
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
            for p in (json_path, md_path):
                z.write(p, f"{folder.name}/{p.name}")
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for c in targets:
            try:
                c.send_file_download(f"{folder.name}.zip", buf.getvalue(), save_immediately=True)
            except Exception:  # noqa: BLE001 - the browser left meanwhile
                pass
        self.notify(client, f"Wrote {json_path.name} and {md_path.name} to {folder}", title="Exported")

    # -- helpers ----------------------------------------------------------------------------
    def _build_arena(self, picks: list[str], n_robots: int | None = None, seed: int | None = None) -> Arena:
        t = self.state.theatre
        seed = t.world_seed if seed is None else seed
        players = [self._player(cat.find(self.catalog, key), seed) for key in picks]
        return Arena(players, layout=t.arena_layout, n_robots=n_robots or t.robots, seed=seed)
