"""`ism-lab render`: a top-down video of policies playing, or of a recording, without a
browser.

    ism-lab render --run runs/a --out a.mp4                       one policy, 1000 decisions
    ism-lab render --run runs/a --compare runs/b greedy --out ab.mp4 --ism
    ism-lab render --run greedy --layout office --robots 6 --decisions 300 --out g.gif
    ism-lab render --recording runs/dashboard/recordings/x.npz --out x.mp4
"""

from __future__ import annotations

import argparse
import time

from ism_lab.errors import UserError

DESCRIPTION = """\
Write a top-down video (.mp4 or .gif) of trained or scripted policies playing: walls,
robots with their headings and sensing squares, packages, trash, laser beams, each
floor's label and running score, and with --ism the ISM the robots received beside each
floor. Several policies (--compare) play side by side on identical worlds, as in the
dashboard's arena. With --recording, a recorded episode is filmed instead."""


def register(sub) -> None:
    p = sub.add_parser(
        "render",
        help="a video of policies playing, or of a recording (.mp4, .gif)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n" + "\n".join(__doc__.split("\n")[3:]),
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--run",
        metavar="PATH",
        help="the policy to film: a run folder (any path, or a bare name under runs/), or random / greedy",
    )
    what.add_argument("--recording", metavar="FILE", help="film a recording (.npz) instead of playing policies")
    p.add_argument(
        "--compare",
        nargs="+",
        default=[],
        metavar="PATH",
        help="up to three more policies (run folders, random, greedy), side by side on the same world",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="the video to write: FILE.mp4 or FILE.gif")
    p.add_argument(
        "--decisions",
        type=int,
        metavar="N",
        help="decisions to play (default 1000 = 100 s), or at most to film of a recording (default: all)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the world and of the actions (default 0)")
    p.add_argument("--layout", help="layout to play on (default: the policies' own)")
    p.add_argument("--robots", type=int, metavar="N", help="team size (default: the first trained policy's)")
    p.add_argument("--ism", action="store_true", help="draw the ISM the robots received beside each floor")
    p.add_argument(
        "--fps",
        type=float,
        default=10.0,
        metavar="F",
        help="pictures per second (default 10: real time, one decision is 0.1 s)",
    )
    p.add_argument(
        "--deterministic",
        action="store_true",
        help="trained policies take their most likely action instead of sampling one",
    )
    p.add_argument("--floor-px", type=int, default=480, metavar="PX", help="pixels per floor side (default 480)")
    p.set_defaults(func=run_render)


def _check(args) -> None:
    """Every flag checked before anything is loaded or written."""
    from ism_lab.theatre.video import check_video_path

    check_video_path(args.out)
    if args.decisions is not None and args.decisions < 1:
        raise UserError(f"--decisions must be at least 1 (got {args.decisions})")
    if not args.fps > 0:
        raise UserError(f"--fps must be above 0 (got {args.fps})")
    if args.robots is not None and args.robots < 1:
        raise UserError(f"--robots must be at least 1 (got {args.robots})")
    if not 64 <= args.floor_px <= 2000:
        raise UserError(f"--floor-px must be between 64 and 2000 (got {args.floor_px})")
    if args.recording and (args.compare or args.layout or args.robots is not None):
        raise UserError("--compare, --layout and --robots choose what plays; a recording has played already")
    if len(args.compare) > 3:
        raise UserError(f"at most 4 policies side by side: --run and up to 3 --compare (got {len(args.compare)})")


def run_render(args) -> int:
    _check(args)
    import torch

    from ism_lab.theatre import film

    torch.set_num_threads(1)  # one small forward pass per floor and decision: threads only contend
    t0 = time.perf_counter()
    if args.recording:
        from ism_lab.theatre.recording import load_recording

        rec = load_recording(args.recording)
        stop = None if args.decisions is None else args.decisions + 1
        path = film.film_recording(args.out, rec, fps=args.fps, ism=args.ism, floor_px=args.floor_px, stop=stop)
        frames, floors = min(len(rec), stop or len(rec)), len(rec.floors)
    else:
        from ism_lab.config import load_experiment
        from ism_lab.theatre.arena import Arena
        from ism_lab.theatre.players import player_for

        experiment = load_experiment(overrides={"layout": args.layout}) if args.layout else None
        players = [
            player_for(text, experiment=experiment, seed=args.seed, deterministic=args.deterministic)
            for text in [args.run, *args.compare]
        ]
        arena = Arena(players, layout=args.layout, n_robots=args.robots, seed=args.seed)
        decisions = args.decisions or 1000
        path = film.film_arena(args.out, arena, decisions, fps=args.fps, ism=args.ism, floor_px=args.floor_px)
        frames, floors = decisions + 1, len(players)
    wall = time.perf_counter() - t0
    print(f"wrote {path}: {frames} pictures of {floors} floor(s) in {wall:.1f} s")
    return 0
