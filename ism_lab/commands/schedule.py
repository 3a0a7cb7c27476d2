"""`ism-lab schedule`: the schedule a run made, from its events.jsonl, as a file that
`ism-lab train --schedule` (or the dashboard) plays again.

    ism-lab schedule --from-run runs/shared_office_20260101-120000 --out changes.yaml
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ism_lab.errors import UserError

DESCRIPTION = """\
Write the schedule of a run: every change its events.jsonl records (a dashboard session's
team, layout, network, occlusion and World tab changes of the training worlds, or a
schedule it ran), each at its step, as a YAML schedule (docs/COMMAND_LINE.md). Changes
of the mode on screen, pauses and edits of the live world alone are not changes of the
training, and are left out."""


def register(sub) -> None:
    p = sub.add_parser(
        "schedule",
        help="write the schedule of changes a run (a dashboard session) made, from its events.jsonl",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--from-run", metavar="RUN", required=True, help="the run folder (a path, or a name under runs/)")
    p.add_argument("--out", metavar="FILE", required=True, help="the schedule file to write (YAML)")
    p.set_defaults(func=run_schedule)


def run_schedule(args) -> int:
    from ism_lab.interventions.schedule import schedule_from_events
    from ism_lab.rl.runs import RunDir

    run = RunDir.from_cli(args.from_run)
    if not run.path.is_dir():
        raise UserError(f"no run at {run.path}")
    if not run.events_path.is_file():
        raise UserError(f"run {run.path} has no events.jsonl: nothing was changed while it trained")
    try:
        schedule = schedule_from_events(run.read_events(), str(run.events_path))
    except ValueError as exc:  # a line of events.jsonl that is no change (edited by hand)
        raise UserError(f"{run.events_path}: a change it records is not valid: {exc}") from None
    out = Path(args.out)
    schedule.write(out)
    print(f"wrote {len(schedule)} changes of {run.path} to {out}")
    return 0
