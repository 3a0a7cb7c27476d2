"""`ism-lab compare`: two sweeps' policies under the evaluation conditions both ran, side
by side, with the difference and its interval (ism_lab/report/compare.py).

    ism-lab compare runs/reproduce/comm_network runs/reproduce/comm_trained_drop
        # ISM-Shared trained over a lossy network against the same mode trained over a
        # perfect one, under each drop rate and delay: does training with faults pay?
    ism-lab compare --study static_configs/studies/interventions.yaml --root runs/reproduce
        # issue 30's study: four arms against their bases, one family (ism_lab/report/study.py)
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser(
        "compare",
        help="two sweeps' policies under the same evaluation conditions, side by side",
        description="Two sweeps' policies under the evaluation conditions both ran (the\n"
        "`conditions` of their configs), with the difference OTHER - BASE and Welch's\n"
        "t interval over seeds, Holm-corrected across the rows; writes COMPARE.md,\n"
        "compare.csv and a figure. With --study, a declared family of such comparisons\n"
        "(static_configs/studies/): its primary endpoint, Holm across the family, in STUDY.md.",
        epilog="example:\n" + "\n".join(__doc__.split("\n")[3:]),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "base", metavar="BASE", nargs="?", help="a sweep output folder (`ism-lab reproduce --out`): the reference"
    )
    p.add_argument("other", metavar="OTHER", nargs="?", help="another sweep output folder, compared against BASE")
    p.add_argument(
        "--study",
        metavar="FILE",
        help="a study file (static_configs/studies/): its declared comparisons, in place of BASE and OTHER",
    )
    p.add_argument(
        "--root",
        metavar="DIR",
        default="runs/reproduce",
        help="with --study: the folder that holds the study's sweeps (default: runs/reproduce)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="where the comparison goes (default: OTHER/compare_<BASE's name>; with --study ROOT/study_<name>)",
    )
    p.set_defaults(func=run_compare)


def run_compare(args) -> int:
    from ism_lab.errors import UserError

    out = Path(args.out) if args.out else None
    if args.study:
        if args.base or args.other:
            raise UserError("compare takes either BASE and OTHER or --study FILE, not both")
        from ism_lab.report.study import write_study

        print(f"study: {write_study(args.study, Path(args.root), out)}")
        return 0
    if not (args.base and args.other):
        raise UserError("compare needs two sweep folders, BASE and OTHER (or --study FILE)")
    from ism_lab.report.compare import write_comparison

    print(f"comparison: {write_comparison(Path(args.base), Path(args.other), out)}")
    return 0
