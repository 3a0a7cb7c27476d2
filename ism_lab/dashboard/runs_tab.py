"""The Runs tab: every policy the catalog found (the dashboard's own runs, the watched
run and sweep folders, the scripted baselines), as a table that sorts and filters; the
policy picked in it plays in the live world, goes to the arena, or is copied here to
train further; and the recordings, to replay.

Controls only enqueue commands (see panels.py); the loop writes the listing back with
`show_listing` and the state with `show_state`.
"""

from __future__ import annotations

import html
import math
from typing import TYPE_CHECKING

import viser

from ism_lab.dashboard.controls import Controls
from ism_lab.dashboard.commands import Cmd
from ism_lab.dashboard.viser_fixes import set_value
from ism_lab.dashboard.settings import GUI_MAX_TEAM, MODE_LABELS, layout_label, layout_labels
from ism_lab.interventions.schedule import schedule_lines
from ism_lab.rl.runs import read_events

if TYPE_CHECKING:
    from ism_lab.theatre.catalog import PolicyEntry

ALL_LAYOUTS = "all layouts"
ALL_MODES = "all modes"
LAYOUT_FILTERS = {ALL_LAYOUTS: None, **{label: name for name, label in layout_labels().items()}}
MODE_FILTERS = {ALL_MODES: None, **{label: name for name, label in MODE_LABELS.items()}}
# label -> (catalog column, descending)
SORTS = {
    "name": ("name", False),
    "layout": ("layout", False),
    "mode": ("mode", False),
    "seed": ("seed", False),
    "steps (most first)": ("steps", True),
    "final reward (best first)": ("final_avg_reward", True),
    "score (best first)": ("eval_score", True),
}
NO_POLICY = "(no policy found)"
NO_RECORDING = "(no recording yet)"
OWN = "this dashboard"


def _num(v, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, int):
        return f"{v:,}"
    return f"{v:,.{digits}f}"


def origin(entry: PolicyEntry, own_root: str | None) -> str:
    """Where a policy comes from, in a word: the sweep's name, the watched folder's, this
    dashboard's runs, or built in."""
    if entry.path is None:
        return "built in"
    if entry.sweep:
        return entry.sweep
    if own_root is not None and entry.source is not None and str(entry.source) == str(own_root):
        return OWN
    return entry.source.name if entry.source is not None else "-"


def policy_labels(entries: list[PolicyEntry], own_root: str | None = None) -> dict[str, str]:
    """label -> key for the Policy dropdown; names that repeat (two sweeps both have
    open_shared_seed0) get where they come from after them."""
    counts: dict[str, int] = {}
    for e in entries:
        counts[e.name] = counts.get(e.name, 0) + 1
    out: dict[str, str] = {}
    for e in entries:
        label = e.name if counts[e.name] == 1 else f"{e.name} [{origin(e, own_root)}]"
        base, k = label, 2
        while label in out:
            label, k = f"{base} #{k}", k + 1
        out[label] = e.key
    return out


# The table fits the right panel: a policy's name with its settings under it, then the
# numbers a comparison starts from. Every setting is labelled in its line.
COLUMNS = ("policy", "layout · mode", "score", "final avg reward", "steps")
SETTINGS = ("seed", "robots", "encoder", "network", "occlusion", "from")
SCORE_LEGEND = (
    "<b>score</b>: the sweep's evaluation, reward per robot per episode with the run's own team "
    "(hover a row: its decisions and actions). <b>final avg reward</b>: training's last average "
    "reward per robot-episode, on its training world's episodes. Other episodes, so other numbers; "
    "the arena's are of its own episodes (Arena tab)."
)


def row_cells(e: PolicyEntry, own_root: str | None) -> list[str]:
    """The row's cells, as COLUMNS names them (the settings go in `settings_line`)."""
    scripted = e.kind == "scripted"
    layout = layout_label(e.layout) if e.layout else "any"
    mode = MODE_LABELS.get(e.mode, e.mode) if e.mode else ("scripted" if scripted else "-")
    return [e.name, f"{layout} · {mode}", _num(e.eval_score), _num(e.final_avg_reward), _num(e.steps)]


def settings_line(e: PolicyEntry, own_root: str | None) -> str:
    values = (
        "-" if e.seed is None else str(e.seed),
        "-" if e.n_robots is None else str(e.n_robots),
        e.encoder or "-",
        e.network or "-",
        "on" if e.occlusion else "off",
        origin(e, own_root),
    )
    return " · ".join(f"{label} {value}" for label, value in zip(SETTINGS, values))


def listing_html(
    entries: list[PolicyEntry], own_root: str | None = None, selected: str | None = None, total: int | None = None
) -> str:
    """The table of policies: small type, scrolling inside the tab; the picked policy's row
    highlighted, and one that cannot be played greyed out with the reason on hover."""
    head = "".join(
        f"<th style='text-align:{'left' if i < 2 else 'right'};padding:2px 3px;position:sticky;top:0;"
        f"background:#f1f3f5'>{html.escape(c)}</th>"
        for i, c in enumerate(COLUMNS)
    )
    rows = []
    label_of_key = {key: label for label, key in policy_labels(entries, own_root).items()}
    for e in entries:
        style = "cursor:pointer" + (
            ";background:#d0ebff" if e.key == selected else ";color:#999" if not e.playable else ""
        )
        title = (
            f" title='{html.escape(e.problem or e.eval_note or '', quote=True)}'" if (e.problem or e.eval_note) else ""
        )
        values = row_cells(e, own_root)
        name = (
            f"<td style='padding:1px 3px;overflow-wrap:anywhere;word-break:break-word'>"
            f"<b>{html.escape(values[0])}</b>"
            f"<div style='color:#666;font-size:9px'>{html.escape(settings_line(e, own_root))}</div></td>"
        )
        cells = name + "".join(
            f"<td style='padding:1px 3px;text-align:{'left' if i == 0 else 'right'};"
            f"{'' if i == 0 else 'white-space:nowrap'}'>{html.escape(c)}</td>"
            for i, c in enumerate(values[1:])
        )
        # a click on the row picks it in Policy (page_scripts.ROW_PICKS)
        pick = html.escape(label_of_key[e.key], quote=True)
        rows.append(f"<tr style='{style}'{title} data-policy='{pick}'>{cells}</tr>")
    shown = len(entries)
    count = f"{shown} of {total} policies" if total is not None and total != shown else f"{shown} policies"
    body = "".join(rows) or f"<tr><td colspan='{len(COLUMNS)}' style='padding:4px 6px'>none match</td></tr>"
    return (
        f"<div style='padding:0 12px'><div style='font-size:11px;color:#555;margin-bottom:2px'>{count}</div>"
        "<div style='max-height:260px;overflow:auto;border:1px solid #dee2e6;border-radius:4px'>"
        "<table style='border-collapse:collapse;font-size:10px;font-family:sans-serif;width:100%' "
        f"data-testid='runs-table'><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>"
        f"<div style='font-size:10px;color:#666;margin-top:2px'>{SCORE_LEGEND}</div></div>"
    )


def details_markdown(e: PolicyEntry | None, own_root: str | None = None) -> str:
    if e is None:
        return ""
    parts = [f"**{e.name}** ({origin(e, own_root)})"]
    if e.path is not None:
        parts.append(f"`{e.path}`")
    if e.kind == "trained":
        comm = e.comm or {}
        net = ", ".join(f"{k} {v}" for k, v in comm.items() if v not in (0, 0.0, None, [])) or "perfect"
        mode = MODE_LABELS.get(e.mode, e.mode) if e.mode is not None else None
        parts.append(
            f"{mode} on {e.layout}, {e.encoder} {e.network}, "
            f"occlusion {'on' if e.occlusion else 'off'}, network {net}, seed {e.seed}, "
            f"{e.n_robots} robots, {_num(e.steps)} steps ({e.status or 'no summary'})"
        )
    else:
        parts.append(
            "scripted policy: reads only the local grid, plays in any mode"
            + (f", on the sweep's {e.layout} world" if e.layout else ", on the training world's settings")
        )
    if e.kind == "trained" and e.path is not None:
        changes = schedule_lines(read_events(e.path))
        if changes:  # the changes it trained through: a schedule's, or a dashboard session's
            parts.append("changes while it trained: " + "; ".join(changes))
    if e.eval_note:
        parts.append(f"score {_num(e.eval_score)}: {e.eval_note}")
    if e.problem:
        parts.append(f"cannot be played: {e.problem}")
    return "  \n".join(parts)


class RunsTab:
    """The Runs tab's controls (built inside the tab by `Panels`)."""

    def __init__(self, gui: viser.GuiApi, c: Controls) -> None:
        self.info = gui.add_markdown("Looking for policies...")
        self.filter_layout = c.dropdown(
            "Show layout",
            LAYOUT_FILTERS,
            Cmd.RUNS_FILTER,
            shows=lambda s: s.theatre.filter_layout,
            send=lambda v: {"layout": LAYOUT_FILTERS[v]},
        )
        self.filter_mode = c.dropdown(
            "Show mode",
            MODE_FILTERS,
            Cmd.RUNS_FILTER,
            shows=lambda s: s.theatre.filter_mode,
            send=lambda v: {"mode": MODE_FILTERS[v]},
        )
        self.sort = c.dropdown(
            "Sort by",
            tuple(SORTS),
            Cmd.RUNS_SORT,
            shows=lambda s: s.theatre.sort if s.theatre.sort in SORTS else "name",
        )
        self.table = gui.add_html(listing_html([]))
        self.labels: dict[str, str] = {}  # Policy dropdown: label -> key
        self.policy = c.dropdown(  # its options and value: show_listing
            "Policy",
            (NO_POLICY,),
            Cmd.SELECT_POLICY,
            send=lambda v: {"key": None if v == NO_POLICY else self.labels.get(v, v)},
            hint="The policy the buttons below act on",
        )
        self.details = gui.add_markdown("")
        self.play = c.button(
            "Play in the live world",
            Cmd.PLAY,
            icon=viser.Icon.PLAYER_PLAY,
            hint="Run this policy in a world of its own experiment",
        )
        self.add_arena = c.button(
            "Add to arena",
            Cmd.ARENA_ADD,
            icon=viser.Icon.LAYOUT_COLUMNS,
            hint="Up to four policies play side by side (Arena tab)",
        )
        self.train_here = c.button(
            "Train from here",
            Cmd.TRAIN_FROM_HERE,
            icon=viser.Icon.COPY,
            hint="Copy this run into the dashboard's runs folder and train the copy",
        )
        self.robots = c.number(
            "Robots per floor",
            Cmd.WATCH_ROBOTS,
            # none chosen yet: each policy plays with its own team, and the field keeps what it showed
            shows=lambda s: s.theatre.robots,
            initial=c.start.team_size,
            step=1,
            hint=f"Team of the watched world and of every arena floor (1 to {GUI_MAX_TEAM})",
        )
        self.world_seed = c.number(
            "World seed",
            Cmd.WORLD_SEED,
            shows=lambda s: s.theatre.world_seed,
            step=1,
            hint="Seed of the watched world and of the arena's floors",
        )
        self.deterministic = c.checkbox(
            "Most likely actions",
            Cmd.DETERMINISTIC,
            shows=lambda s: s.theatre.deterministic,
            hint="Off: actions sampled from the policy, as in training. On: each branch's most likely action",
        )
        self.show_training = c.button(
            "Back to training",
            Cmd.SHOW_TRAINING,
            icon=viser.Icon.ARROW_BACK,
            hint="The live world shows the trainers' policy again",
        )
        self.refresh = c.button("Look for new runs", Cmd.RESCAN, icon=viser.Icon.REFRESH)
        with gui.add_folder("Recordings"):
            self.recordings_info = gui.add_markdown("")
            self.recording = c.dropdown("Recording", (NO_RECORDING,), Cmd.SELECT_RECORDING)  # show_recordings
            self.replay = c.button("Replay", Cmd.REPLAY, icon=viser.Icon.PLAYER_TRACK_NEXT)

    # -- the loop writes back ------------------------------------------------------------
    def show_listing(
        self,
        shown: list[PolicyEntry],
        total: int,
        selected: str | None,
        own_root: str | None,
        selected_entry: PolicyEntry | None,
        info: str,
    ) -> None:
        self.table.content = listing_html(shown, own_root, selected, total)
        self.labels = policy_labels(shown, own_root)
        if selected_entry is not None and selected not in self.labels.values():
            # the filter hides the policy picked: Policy still shows it, so that Play, Add to
            # arena and Train from here act on what is shown (and the scene plays)
            assert selected is not None  # selected_entry is the entry of the key selected
            self.labels = {f"{selected_entry.name} (hidden by the filter)": selected, **self.labels}
        options = tuple(self.labels) or (NO_POLICY,)
        if tuple(self.policy.options) != options:
            self.policy.options = options
        chosen = next((label for label, key in self.labels.items() if key == selected), None)
        set_value(self.policy, chosen or options[0])
        self.details.content = details_markdown(selected_entry, own_root)
        self.info.content = info

    def show_recordings(self, names: list[str], selected: str | None, info: str) -> None:
        options = tuple(names) or (NO_RECORDING,)
        if tuple(self.recording.options) != options:
            self.recording.options = options
        set_value(self.recording, selected if selected in options else options[-1])
        self.recordings_info.content = info
