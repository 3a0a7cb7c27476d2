"""The status line above the controls: steps, steps/s, episodes, elapsed, ETA and
the progress bar's value, from the selected trainer's last status message."""

from __future__ import annotations

from ism_lab.dashboard.settings import MODE_LABELS


def hms(seconds: float | None) -> str:
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "-"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def status_markdown(
    *,
    mode: str,
    status: dict,
    error: str | None,
    paused: bool,
    train_all: bool,
    target: int,
    scene_rate: float,
    live: tuple[int, int, int],
    others: dict[str, int | None],
) -> tuple[str, float]:
    """(markdown, progress in percent)."""
    steps = int(status.get("steps") or 0)
    rate = status.get("steps_per_s")
    if error:
        state = f"trainer stopped: {error}"
    elif not status:
        state = "starting the trainer..."
    elif status.get("completed"):
        state = "finished (target reached)"
    elif paused:
        state = "paused"
    else:
        state = "training" + (" (all modes)" if train_all else "")
    left = max(target - steps, 0)
    eta = left / rate if rate and not paused and not status.get("completed") else None
    progress = min(100.0, 100.0 * steps / target)
    others_txt = ", ".join(f"{MODE_LABELS[m]} {s:,}" for m, s in others.items() if s is not None)
    lines = [
        f"**{MODE_LABELS[mode]}**: {state}",
        f"Steps **{steps:,}** / {target:,} ({progress:.1f}%) · "
        f"{'-' if rate is None else f'{rate:,.0f}'} steps/s · episodes {int(status.get('episodes_total') or 0):,}",
        f"Elapsed {hms(status.get('wall_time'))} · ETA {hms(eta)}",
        f"Live world: {live[0]} robots, {live[1]} packages, {live[2]} trash · scene {scene_rate:.0f} updates/s",
    ]
    if others_txt:
        lines.append(f"Other modes: {others_txt} steps")
    return "  \n".join(lines), progress
