"""The Arena tab: the policies picked for the arena (Runs tab: "Add to arena"), its
layout, start and stop; the scoreboard (each floor's team score, packages, trash and
the paper's average reward so far), the results table (a row per finished episode,
with the mean and an interval once there are several) and its export.

Tables are Markdown built from the arena's own numbers (`theatre.arena`); the loop
writes them back a few times a second.
"""

from __future__ import annotations

import html
import math

import viser

from ism_lab.dashboard.arena_view import MAX_FLOORS
from ism_lab.dashboard.controls import Controls
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.settings import layout_labels
from ism_lab.theatre.arena import SCORES_DIFFER, team_note

OWN_LAYOUT = "the policies' own"
ARENA_LAYOUTS = {OWN_LAYOUT: None, **{label: name for name, label in layout_labels().items()}}
ISM_FLOORS = {f"floor {i + 1}": i for i in range(MAX_FLOORS)}


def _n(v, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:,.{digits}f}"
    return f"{v:,}"


def html_table(headers: list[str], rows: list[list[str]], testid: str) -> str:
    """A small-type table that fits the narrow tab: the first column (a policy's name)
    left and wrapping anywhere, the numbers right and whole."""

    def cells(values, tag):
        return "".join(
            f"<{tag} style='padding:1px 3px;text-align:{'left' if i == 0 else 'right'};"
            + ("overflow-wrap:anywhere;word-break:break-word" if i == 0 else "white-space:nowrap")
            + f"'>{html.escape(v)}</{tag}>"
            for i, v in enumerate(values)
        )

    body = "".join(f"<tr>{cells(r, 'td')}</tr>" for r in rows)
    return (
        f"<div style='overflow-x:auto;padding:0 12px'><table data-testid='{testid}' style='border-collapse:"
        f"collapse;font-size:10px;font-family:sans-serif;width:100%'><thead><tr style='background:#f1f3f5'>"
        f"{cells(headers, 'th')}</tr></thead><tbody>{body}</tbody></table></div>"
    )


def scoreboard_html(board: list[dict]) -> str:
    if not board:
        return ""
    d = board[0]
    rows = [
        [f"{i + 1}. {r['floor']}", _n(r["team_score"], 1), _n(r["packages"], 0), _n(r["trash"], 0), _n(r["avg_reward"])]
        for i, r in enumerate(board)
    ]
    note = team_note(board)
    return (
        f"<div style='padding:0 12px;font-size:13px'><b>Scoreboard</b> · episode {d['episode']}, decision "
        f"{d['episode_decision']:,} · {d.get('n_robots', '?')} robots per floor</div>"
        + (
            f"<div style='padding:2px 12px;font-size:11px;color:#b35c00' data-testid='arena-team-note'>"
            f"{html.escape(note)}</div>"
            if note
            else ""
        )
        + html_table(["policy", "team score", "pack.", "trash", "avg reward"], rows, "arena-scoreboard")
        + "<div style='padding:2px 12px;font-size:11px;color:#666'>So far, over every decision played, in "
        f"episodes of {d.get('episode_length', '?')} decisions. Team score: the reward summed over the "
        "team. Average reward: each robot's episode reward, averaged over the robot-episodes that ended "
        f"(the paper's, as in training). {html.escape(SCORES_DIFFER)}</div>"
    )


def _interval_cell(row: dict, key: str) -> str:
    if row.get(key) is None:
        return "-"
    if row.get(f"{key}_low") is None:
        return _n(row[key])
    return f"{_n(row[key])} ({_n(row[key + '_low'])} to {_n(row[key + '_high'])})"


def results_html(summary: list[dict], results: list[dict], confidence: float = 0.95) -> str:
    if not results:
        return (
            "<div style='padding:0 12px;font-size:12px;color:#666'><b>Results</b>: a row per finished "
            "episode appears here.</div>"
        )
    pct = round(100 * confidence)
    number = {s["floor"]: f"{i + 1}. {s['floor']}" for i, s in enumerate(summary)}
    mean_rows = [
        [number[s["floor"]], str(s["episodes"]), _interval_cell(s, "avg_reward"), _interval_cell(s, "team_score")]
        for s in summary
    ]
    latest = [r for s in summary for r in [x for x in results if x["floor"] == s["floor"]][-12:]]
    episode_rows = [
        [
            number[r["floor"]],
            str(r["episode"]),
            _n(r["team_score"], 1),
            _n(r["packages"], 0),
            _n(r["trash"], 0),
            _n(r["avg_reward"]),
        ]
        for r in latest
    ]
    return (
        f"<div style='padding:0 12px;font-size:13px'><b>Results</b> · mean over finished episodes "
        f"({pct}% interval once there are two)</div>"
        + html_table(["policy", "episodes", "avg reward", "team score"], mean_rows, "arena-summary")
        + "<div style='height:6px'></div>"
        + html_table(["policy", "ep.", "team score", "pack.", "trash", "avg reward"], episode_rows, "arena-results")
    )


def picks_markdown(names: list[str], running: list[str] | None) -> str:
    picked = (
        ", ".join(f"{i + 1}. `{n}`" for i, n in enumerate(names))
        if names
        else "none yet: pick a policy in the Runs tab and press *Add to arena* (two to four)"
    )
    line = f"**Picked:** {picked}"
    if running:
        line += (
            "  \n**Playing** (floors 1 to "
            + str(len(running))
            + ", left to right"
            + (", top row first" if len(running) == 4 else "")
            + "): "
            + " vs ".join(f"{i + 1}. `{n}`" for i, n in enumerate(running))
        )
    return line


class ArenaTab:
    def __init__(self, gui: viser.GuiApi, c: Controls) -> None:
        gui.add_markdown(
            "Two to four policies, one floor each, side by side on the same seeded world "
            "(the same starts, items and respawns), stepping in lockstep at the watch speed."
        )
        self.picks = gui.add_markdown(picks_markdown([], None))
        self.layout = c.dropdown(
            "Arena layout",
            ARENA_LAYOUTS,
            Cmd.ARENA_LAYOUT,
            # a layout not offered (or none): the policies' own
            shows=lambda s: s.theatre.arena_layout if s.theatre.arena_layout in ARENA_LAYOUTS.values() else None,
            hint="The policies' own layout (they must agree), or one for all floors",
        )
        self.start = c.button("Start arena", Cmd.ARENA_START, icon=viser.Icon.PLAYER_PLAY)
        self.stop = c.button("Stop arena", Cmd.ARENA_STOP, icon=viser.Icon.PLAYER_STOP)
        self.clear = c.button("Clear picks", Cmd.ARENA_CLEAR, icon=viser.Icon.TRASH)
        self.ism_floor = c.dropdown(
            "ISM panel shows", ISM_FLOORS, Cmd.ARENA_ISM_FLOOR, shows=lambda s: s.theatre.arena_ism_floor
        )
        # above the scoreboard and the results, which grow as episodes end: a button
        # below them would move under the pointer while the arena plays
        self.export = c.button(
            "Export arena results",
            Cmd.ARENA_EXPORT,
            icon=viser.Icon.TABLE_EXPORT,
            hint="JSON and Markdown, like a run summary, in the runs folder's arena/",
        )
        self.export_info = gui.add_markdown("")
        self.scoreboard = gui.add_html("")
        self.results = gui.add_html("")

    def show_state(self, pick_names: list[str], running: list[str] | None) -> None:
        """What the controls (`Controls.show`) do not show: the picks, and Stop."""
        self.picks.content = picks_markdown(pick_names, running)
        self.stop.visible = running is not None  # the arena is on screen

    def show_numbers(self, board: list[dict], summary: list[dict], results: list[dict], confidence: float) -> None:
        text = scoreboard_html(board)
        if self.scoreboard.content != text:
            self.scoreboard.content = text
        text = results_html(summary, results, confidence) if board else ""
        if self.results.content != text:
            self.results.content = text
