"""Export: the run summary written into the run folder (`export/` inside it) and
zipped for the browser to download.

    export/summary.json   settings (with the network, `comm`, and occlusion), the per-mode
                          table, the live changes (events)
    export/summary.md     the same tables in Markdown
    export/metrics.csv    every metrics row the dashboard holds, all modes, long format
    export/curves.png     average reward vs steps (all modes, live changes marked),
                          packages and trash per episode, losses and entropy
"""

from __future__ import annotations

import csv
import io
import json
import time
import zipfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display in a server; never opens a window
from matplotlib.figure import Figure  # noqa: E402

from ism_lab.dashboard.history import FIELDS, History  # noqa: E402
from ism_lab.dashboard.network import describe_comm  # noqa: E402
from ism_lab.dashboard.plots import MODE_COLORS  # noqa: E402
from ism_lab.dashboard.settings import MODE_LABELS  # noqa: E402
from ism_lab.files import atomic_write_bytes  # noqa: E402
from ism_lab.interventions.changes import KINDS  # noqa: E402
from ism_lab.rl.runs import read_events  # noqa: E402

FILES = ("summary.json", "summary.md", "metrics.csv", "curves.png")


def _fmt(v, digits: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:,.{digits}f}"
    if isinstance(v, int):
        return f"{v:,}"
    return str(v)


def markdown(summary: dict) -> str:
    lines = [
        f"# ISM Lab run summary: {summary['run']}",
        "",
        f"Exported {summary['exported_at']} from `ism-lab serve`. Mode on screen: "
        f"**{MODE_LABELS[summary['settings']['mode']]}**, layout **{summary['settings']['layout']}**, "
        f"team of **{summary['settings']['team_size']}**.",
        "",
        "## Training, per mode",
        "",
        "| mode | steps | episodes | average reward | max average reward (at step) | packages / episode "
        "| trash / episode | steps/s | run |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in summary["modes"]:
        at = f" ({_fmt(r['max_avg_reward_step'], 0)})" if r.get("max_avg_reward_step") is not None else ""
        lines.append(
            f"| {MODE_LABELS[r['mode']]} | {_fmt(r['steps'])} | {_fmt(r['episodes'])} | "
            f"{_fmt(r['avg_reward'])} | {_fmt(r['max_avg_reward'])}{at} | {_fmt(r['packages_per_episode'])} | "
            f"{_fmt(r['trash_per_episode'])} | {_fmt(r['steps_per_s'], 0)} | {r.get('run') or '-'} |"
        )
    st = summary["settings"]
    if "comm" in st:
        lines += [
            "",
            "## Network and sensing",
            "",
            f"ISM-Shared's network: {describe_comm(st['comm'])}. "
            f"Walls block the view: **{'on' if st.get('occlusion') else 'off'}**.",
        ]
    lines += [
        "",
        "## Live world",
        "",
        "| robots | packages | trash |",
        "| ---: | ---: | ---: |",
        f"| {summary['live']['robots']} | {summary['live']['packages']} | {summary['live']['trash']} |",
        "",
    ]
    lines += ["## Live changes in this run (events.jsonl)", ""]
    if summary["events"]:
        lines += ["| step | change | details |", "| ---: | --- | --- |"]
        for e in summary["events"]:
            details = ", ".join(f"{k}={v}" for k, v in e.items() if k not in ("step", "kind", "time", "wall_time"))
            lines.append(f"| {_fmt(e.get('step'))} | {e.get('kind')} | {details} |")
    else:
        lines.append("None yet.")
    lines += ["", "![curves](curves.png)", ""]
    return "\n".join(lines)


def metrics_csv(history: History) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=("mode",) + FIELDS)
    w.writeheader()
    for row in history.all_rows():
        w.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in ("mode",) + FIELDS})
    return buf.getvalue()


def curves_png(history: History, selected: str, events: list[dict]) -> bytes:
    fig = Figure(figsize=(12, 4), dpi=110, layout="constrained")
    ax_r, ax_i, ax_l = fig.subplots(1, 3)
    with history.lock:
        series = {m: h.series("avg_reward") for m, h in history.modes.items()}
        sel = history.modes[selected]
        items = {k: sel.series(k) for k in ("packages", "trash")}
        losses = {k: sel.series(k) for k in ("policy_loss", "value_loss", "entropy")}
    for mode, (x, y) in series.items():
        if len(x):
            ax_r.plot(x, y, color=MODE_COLORS[mode], label=MODE_LABELS[mode])
    for e in events:
        if e.get("kind") in KINDS or e.get("kind") == "mode":  # every change, and the mode on screen
            ax_r.axvline(e.get("step", 0), color="0.6", lw=0.8, ls="--")
    ax_r.set(title="Average reward vs steps", xlabel="steps", ylabel="average reward")
    for k, (x, y) in items.items():
        if len(x):
            ax_i.plot(x, y, label=k)
    ax_i.set(title=f"{MODE_LABELS[selected]}: per robot-episode", xlabel="steps")
    for k, (x, y) in losses.items():
        if len(x):
            ax_l.plot(x, y, label=k.replace("_", " "))
    ax_l.set(title=f"{MODE_LABELS[selected]}: losses and entropy", xlabel="steps")
    for ax in (ax_r, ax_i, ax_l):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
        else:  # e.g. no robot-episode has ended yet (an episode is 1000 decisions)
            ax.text(0.5, 0.5, "no data yet", ha="center", va="center", transform=ax.transAxes, color="0.5")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def export_summary(
    run_name: str,
    run_path: Path,
    history: History,
    settings: dict,
    live: dict,
    selected: str,
    runs_by_mode: dict[str, str | None],
) -> tuple[Path, bytes]:
    """Write the four files into `<run>/export/`; return that folder and a zip of it."""
    out = Path(run_path) / "export"
    events = read_events(run_path)
    table = history.table()
    for row in table:
        row["run"] = runs_by_mode.get(row["mode"])
    summary = {
        "run": run_name,
        "exported_at": time.strftime("%Y-%m-%d %H:%M:%S"),
        "settings": settings,
        "live": live,
        "modes": table,
        "events": events,
    }
    files = {
        "summary.json": json.dumps(summary, indent=2, default=float).encode(),
        "summary.md": markdown(summary).encode(),
        "metrics.csv": metrics_csv(history).encode(),
        "curves.png": curves_png(history, selected, events),
    }
    for name, data in files.items():
        atomic_write_bytes(out / name, data)
    zbuf = io.BytesIO()
    with zipfile.ZipFile(zbuf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            z.writestr(f"{run_name}/{name}", data)
    return out, zbuf.getvalue()
