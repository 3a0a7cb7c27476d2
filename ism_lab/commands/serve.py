"""`ism-lab serve`: the live experiment dashboard in the browser.

    ism-lab serve                                   # http://127.0.0.1:8080
    ism-lab serve --config static_configs/dashboard.yaml --port 8090
    ism-lab serve --host 0.0.0.0 --allow-remote     # reachable from other machines
    ism-lab serve --watch out/sweep runs/my_run     # look at a sweep's and a run's policies

Opening the printed URL shows training already running (open warehouse, 4 robots,
ISM-Shared by default). Ctrl+C stops it; every trainer saves a checkpoint first. With
--watch nothing trains until asked, and the scene plays the first policy named.
"""

from __future__ import annotations

import argparse
import signal
import sys

from ism_lab.errors import UserError
from ism_lab.experiment_flags import add_logger_arg, logger_names
from ism_lab.methods import MODE_CHOICES

LOCAL_HOSTS = {"127.0.0.1", "localhost", "::1"}
DESCRIPTION = """\
The live experiment dashboard in the browser. Opening the printed URL shows training
already running (open warehouse, 4 robots, ISM-Shared by default); every control acts
while it runs. Ctrl+C or SIGTERM stops it, and every trainer saves a checkpoint first.

--watch opens run folders and sweep output folders (`ism-lab reproduce --out`) read
only: the Runs tab lists their policies (and the scripted baselines) to play, to put
side by side in the arena, or to copy into the runs folder and train further. Nothing
trains until asked (Start training), and the scene opens playing the first policy."""
EXAMPLES = """\
examples:
  ism-lab serve                                   # http://127.0.0.1:8080
  ism-lab serve --config static_configs/dashboard.yaml --port 8090
  ism-lab serve --mode local --layout office --robots 6 --runs-dir runs/demo
  ism-lab serve --host 0.0.0.0 --allow-remote     # reachable from other machines (no login!)
  ism-lab serve --watch out/reproduce             # a finished sweep's policies, read only
  ism-lab serve --watch runs/a runs/b --runs-dir runs/theatre   # two runs; recordings go to runs/theatre"""


def register(sub) -> None:
    p = sub.add_parser(
        "serve",
        help="live dashboard: train and watch in the browser",
        description=DESCRIPTION,
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--config", metavar="YAML", help="dashboard config (default: static_configs/dashboard.yaml)")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1: this machine only; anything else needs --allow-remote)",
    )
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; if it is busy, the next free one)")
    p.add_argument(
        "--allow-remote",
        action="store_true",
        help="let --host reach beyond this machine; there is no login, so anyone who reaches the port "
        "controls training",
    )
    p.add_argument("--mode", help=f"mode on screen at start: {MODE_CHOICES} (default from the config: shared)")
    p.add_argument("--layout", help="layout at start: a name or a layout file (default from the config: open)")
    p.add_argument("--robots", type=int, metavar="N", help="team size at start, 1 to 16 (default from the config: 4)")
    p.add_argument("--runs-dir", metavar="DIR", help="where the runs go (default from the config: runs/dashboard)")
    p.add_argument(
        "--watch",
        nargs="+",
        metavar="PATH",
        default=[],
        help="run folders, sweep output folders or folders of runs to list and play, read only; "
        "no trainer starts until asked",
    )
    add_logger_arg(p)
    p.set_defaults(func=run_serve)


def check_host(host: str, allow_remote: bool) -> None:
    """Anyone who can reach the port can drive training, save files and read run
    folders: binding beyond this machine has to be asked for explicitly."""
    if host in LOCAL_HOSTS:
        return
    if not allow_remote:
        raise UserError(
            f"--host {host} would let other machines reach the dashboard; pass --allow-remote "
            "as well if that is what you want (default: 127.0.0.1)"
        )
    print(
        f"ism-lab serve: WARNING: binding {host}: anyone who can reach this port can control "
        "training and write files in the run folders. There is no login.",
        file=sys.stderr,
        flush=True,
    )


def _stop_like_ctrl_c(signum, frame) -> None:
    """SIGTERM (a service manager, `kill`) stops as cleanly as Ctrl+C."""
    raise KeyboardInterrupt


def run_serve(args) -> int:
    from ism_lab.dashboard.settings import load_dashboard_config

    if not 0 < args.port < 65536:
        raise UserError(f"--port must be 1..65535 (got {args.port})")
    check_host(args.host, args.allow_remote)
    overrides = {
        k: v
        for k, v in {
            "mode": args.mode,
            "layout": args.layout,
            "team_size": args.robots,
            "runs_dir": args.runs_dir,
            "loggers": logger_names(args.logger),
        }.items()
        if v is not None
    }
    cfg = load_dashboard_config(args.config, overrides)
    if cfg.loggers is not None:
        from ism_lab.rl.loggers import check_loggers

        check_loggers(cfg.loggers)

    from ism_lab.dashboard.server import Dashboard

    dash = Dashboard(cfg, host=args.host, port=args.port, watch=args.watch)
    signal.signal(signal.SIGTERM, _stop_like_ctrl_c)
    dash.start()
    if dash.port != args.port:
        print(f"ism-lab serve: port {args.port} is busy, using {dash.port}", flush=True)
    if args.watch:
        print(
            f"ism-lab serve: watching {len(dash.watch_paths)} folder(s), {len(dash.catalog)} policies listed; "
            "nothing trains until asked",
            flush=True,
        )
    print(f"ism-lab serve: dashboard at {dash.url}  (Ctrl+C to stop)", flush=True)
    try:
        dash.wait()
    except KeyboardInterrupt:
        print("ism-lab serve: stopping (trainers save a checkpoint)...", flush=True)
    finally:
        dash.stop()
    return 0
