"""`ism-lab compare`: two sweeps' policies under the evaluation conditions both ran, side
by side, with the difference and its interval (ism_lab/report/compare.py).

    ism-lab compare runs/reproduce/comm_network runs/reproduce/comm_trained_drop
        # ISM-Shared trained over a lossy network against the same mode trained over a
        # perfect one, under each drop rate and delay: does training with faults pay?
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser(
        "compare",
        help="two sweeps' policies under the same evaluation conditions, side by side",
        description="Two sweeps' policies under the evaluation conditions both ran (the\n"
        "`conditions` of their configs), with the difference OTHER - BASE and a\n"
        "bootstrap interval over seeds; writes COMPARE.md, compare.csv and a figure.",
        epilog="example:\n" + "\n".join(__doc__.split("\n")[3:]),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("base", metavar="BASE", help="a sweep output folder (`ism-lab reproduce --out`): the reference")
    p.add_argument("other", metavar="OTHER", help="another sweep output folder, compared against BASE")
    p.add_argument("--out", metavar="DIR", help="where the comparison goes (default: OTHER/compare_<BASE's name>)")
    p.set_defaults(func=run_compare)


def run_compare(args) -> int:
    from ism_lab.report.compare import write_comparison

    path = write_comparison(Path(args.base), Path(args.other), Path(args.out) if args.out else None)
    print(f"comparison: {path}")
    return 0
