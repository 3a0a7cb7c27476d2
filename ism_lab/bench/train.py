"""`ism-lab bench train`: end-to-end PPO throughput (collection + updates, the real
training loop with its run folder, checkpoint and metrics) in agent steps per second,
with the experiment's hyperparameters (the ML-Agents defaults unless overridden).

`--modes local shared mappo commnet --rounds 3` measures several methods side by side:
round after round, each mode once per round in the order given, so a machine that other
jobs share slows them alike; then a table with every round's figure, the median, and
the median against ISM-Shared's (when it is among them).

`--baseline DIR` measures every figure twice per round, once with the code checked out in
DIR (run by DIR's own venv) and once with this one, alternating which goes first, each in
a process of its own, and prints old, new and their ratio; `--encoders cnn mlp` repeats
the whole for each encoder. Each figure has the machine's limit beside it
(`ism_lab/bench/limit.py`): the agent steps/s that the config's multiply-adds would allow
at this core's measured matmul rate, on one core and on all of them."""

from __future__ import annotations

import json
import tempfile

from ism_lab.experiment_flags import add_config_arg, add_set_arg
from ism_lab.methods import MODE_CHOICES


def add_train_bench_args(p) -> None:
    add_config_arg(p)
    p.add_argument("--layout", default=None, help="layout (default: the config's)")
    p.add_argument("--mode", default=None, help=f"{MODE_CHOICES} (default: the config's)")
    p.add_argument(
        "--modes",
        nargs="+",
        default=None,
        metavar="MODE",
        help="several modes side by side, alternating (e.g. --modes local global shared mappo commnet)",
    )
    p.add_argument(
        "--rounds",
        type=int,
        default=1,
        metavar="R",
        help="with --modes: how many times each mode runs, alternating (default 1)",
    )
    p.add_argument("--robots", type=int, default=None, metavar="N", help="robots per team (default: the config's)")
    p.add_argument("--device", default=None, help="auto | cpu | cuda (default: the config's)")
    p.add_argument(
        "--seconds", type=float, default=15.0, metavar="S", help="how long to train, in whole updates (default 15)"
    )
    add_set_arg(p)
    p.add_argument("--json", action="store_true", help='print {"mode", "n_robots", "agent_steps_per_s", ...}')
    p.add_argument(
        "--baseline",
        metavar="DIR",
        default=None,
        help="old code to compare with: a checkout with its own venv (DIR/.venv); every figure is "
        "measured with it and with this code, alternating, in separate processes",
    )
    p.add_argument(
        "--encoders",
        nargs="+",
        default=None,
        choices=("cnn", "mlp"),
        metavar="ENC",
        help="with --baseline: each figure for each encoder (e.g. --encoders cnn mlp)",
    )
    p.add_argument(
        "--networks",
        action="store_true",
        help="instead: PPO-update and inference throughput of candidate networks (mlp and cnn) "
        "on synthetic ISM-Shared observations (how the default network was chosen)",
    )
    p.add_argument(
        "--threads", type=int, nargs="+", default=[1, 2], metavar="N", help="torch threads for --networks (default 1 2)"
    )
    p.add_argument(
        "--profile",
        action="store_true",
        help="instead: where an agent step's time goes (world, observations, acting, GAE, the "
        "update's forward, backward and optimiser, copies), multiply-adds, the core's measured "
        "rates and the limit they set (ism_lab/bench/profile.py)",
    )
    p.add_argument(
        "--updates",
        type=int,
        default=3,
        metavar="U",
        help="with --profile: updates profiled after one of warm-up (default 3); with --baseline, "
        "--rounds profiles of each side, alternating",
    )
    p.add_argument(
        "--cpu-time",
        action="store_true",
        help="with --profile: book this process's CPU time, not wall time (a machine other jobs share)",
    )


# (label, hidden_units, num_layers, shared_trunk, encoder)
CANDIDATES = [
    ("2x128 shared trunk", 128, 2, True, "mlp"),
    ("2x128 separate critic", 128, 2, False, "mlp"),
    ("1x256 shared trunk", 256, 1, True, "mlp"),
    ("1x256 separate critic", 256, 1, False, "mlp"),
    ("2x64 shared trunk", 64, 2, True, "mlp"),
    ("cnn, 2x128 shared trunk", 128, 2, True, "cnn"),
]


def network_bench(threads: int, seconds: float) -> list[dict]:
    """Samples/s of one full PPO update (the real ppo_update: GAE, 3 epochs of minibatch
    1024, Adam, clipping) over a 10240-step buffer, and of acting on 160 robots."""
    import time

    import torch

    from ism_lab.config import ISMConfig, WorldConfig
    from ism_lab.env import observation_layout
    from ism_lab.ppo_config import PPOConfig
    from ism_lab.rl.networks import ActorCritic, MultiCategorical
    from ism_lab.rl.normalise import RunningMeanStd
    from ism_lab.rl.update import ppo_update
    from ism_lab.rl.rollout import Rollout

    torch.set_num_threads(threads)
    pc = PPOConfig()
    nvec = [3, 3, 3, 2]
    layout = observation_layout(WorldConfig(), ISMConfig(), "shared")
    obs_dim = ActorCritic.for_env(pc, layout, nvec).obs_dim
    T, A = pc.time_horizon, pc.buffer_size // pc.time_horizon
    g = torch.Generator().manual_seed(0)
    buf = Rollout.allocate(T, A, obs_dim, len(nvec), "cpu")
    # sparse non-negative counts, like the grid and ISM channels
    buf.obs.copy_((torch.rand(T, A, obs_dim, generator=g) < 0.05).float())
    buf.actions.copy_(torch.stack([torch.randint(0, n, (T, A), generator=g) for n in nvec], -1))
    buf.logprobs.fill_(-4.0)
    buf.rewards.copy_(torch.randn(T, A, generator=g) * 0.1)
    buf.next_value = torch.zeros(A)
    dist = MultiCategorical(nvec)
    out = []
    for label, hidden, layers, shared, encoder in CANDIDATES:
        net = ActorCritic.for_env(
            pc.model_copy(
                update={"hidden_units": hidden, "num_layers": layers, "shared_trunk": shared, "encoder": encoder}
            ),
            layout,
            nvec,
        )
        opt = torch.optim.Adam(net.parameters(), lr=pc.learning_rate, eps=pc.adam_eps)
        norm = RunningMeanStd()
        ppo_update(net, opt, dist, norm, buf, pc, 0.2, 5e-3)  # warm-up
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds or n == 0:
            ppo_update(net, opt, dist, norm, buf, pc, 0.2, 5e-3)
            n += 1
        update_s = (time.perf_counter() - t0) / n
        x = buf.obs[0, :160]
        with torch.inference_mode():
            k, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds / 4 or k == 0:
                dist.sample(net(x)[0])
                k += 1
            act_ms = (time.perf_counter() - t0) / k * 1e3
        out.append(
            {
                "network": label,
                "threads": threads,
                "params": sum(p.numel() for p in net.parameters()),
                "update_s": round(update_s, 4),
                "train_samples_per_s": round(pc.num_epoch * pc.buffer_size / update_s),
                "update_bound_agent_steps_per_s": round(pc.buffer_size / update_s),
                "act_160_robots_ms": round(act_ms, 3),
            }
        )
    return out


def run_train_bench(args) -> int:
    from ism_lab.config import load_experiment
    from ism_lab.errors import UserError
    from ism_lab.experiment_flags import experiment_overrides

    if args.seconds <= 0:
        raise UserError("--seconds must be positive")
    if args.networks:
        for threads in args.threads:
            for row in network_bench(threads, min(args.seconds, 3.0)):
                print(
                    json.dumps(row)
                    if args.json
                    else f"{row['network']:<22} {row['threads']} thr  {row['params']:>7} params  update "
                    f"{row['update_s']:.3f} s/10240 steps = {row['train_samples_per_s']:>7} samples/s "
                    f"(caps training at {row['update_bound_agent_steps_per_s']:>6} steps/s); "
                    f"act 160 robots {row['act_160_robots_ms']:.2f} ms"
                )
        return 0
    if args.profile:
        from ism_lab.bench.profile import run_profile

        if args.modes or args.encoders:
            raise UserError("--profile takes one --mode and the config's encoder (--set ppo.encoder=mlp)")
        overrides = experiment_overrides(args)
        load_experiment(args.config, overrides=overrides)  # a bad config fails here, with its message
        return run_profile(args, overrides)
    if args.baseline:
        return before_after(args)
    if args.encoders:
        raise UserError("--encoders goes with --baseline")
    if args.modes:
        return modes_bench(args)
    cfg = load_experiment(args.config, overrides=experiment_overrides(args))
    out = bench_once(cfg, args.seconds)
    print(json.dumps(out) if args.json else line(out))
    return 0


def bench_once(cfg, seconds: float) -> dict:
    """Train `cfg` for `seconds` in a temporary run folder; the throughput figures, and the
    machine's limit for the config beside them."""
    from ism_lab.bench.limit import limit
    from ism_lab.rl.ppo import train
    from ism_lab.rl.runs import RunDir

    with tempfile.TemporaryDirectory(prefix="ism-lab-bench-") as tmp:
        run = RunDir("bench", root=tmp)
        run.create(cfg.model_dump(mode="json"))
        result = train(cfg, run, progress=False, time_limit=seconds)
    session = result["session"]
    lim = limit(cfg)  # after training, so that its measurements cannot slow it
    return {
        "mode": cfg.mode,
        "n_robots": cfg.world.n_robots,
        "agent_steps_per_s": round(result["steps_per_s"], 1),
        "layout": cfg.layout,
        "steps": result["steps"],
        "seconds": result["wall_time"],
        "updates": result["updates"],
        "n_envs": result["n_envs"],
        "batch_steps": result["batch_steps"],
        "collect_s": session["collect_s"],
        "update_s": session["update_s"],
        "device": result["device"],
        "torch_threads": result["torch_threads"],
        "encoder": cfg.ppo.encoder,
        **{k: lim[k] for k in ("macs_per_step", "cores", "limit_1_core", "limit_all_cores")},
    }


def line(out: dict) -> str:
    from ism_lab.bench.limit import limit_text

    share = out["update_s"] / max(out["collect_s"] + out["update_s"], 1e-9)
    return (
        f"train {out['mode']} {out['layout']} {out['n_robots']} robots, {out['n_envs']} worlds: "
        f"{out['agent_steps_per_s']:.0f} agent steps/s end to end ({out['steps']} steps in "
        f"{out['seconds']:.1f} s; {out['updates']} updates of {out['batch_steps']} steps; "
        f"{share:.0%} of the time in PPO updates; {out['device']}, {out['torch_threads']} threads); "
        f"{limit_text(out)}"
    )


def modes_bench(args) -> int:
    """Every mode of --modes once per round, alternating; then the table."""
    import statistics

    from ism_lab.bench.limit import limit
    from ism_lab.config import load_experiment
    from ism_lab.errors import UserError
    from ism_lab.experiment_flags import experiment_overrides
    from ism_lab.methods import METHODS, method

    if args.mode is not None:
        raise UserError("give either --mode or --modes, not both")
    if args.rounds < 1:
        raise UserError(f"--rounds must be at least 1 (got {args.rounds})")
    modes = list(dict.fromkeys(method(m).name for m in args.modes))  # an unknown mode: the list
    base = experiment_overrides(args)
    cfgs = {m: load_experiment(args.config, overrides={**base, "mode": m}) for m in modes}
    rates: dict[str, list[float]] = {m: [] for m in modes}
    for r in range(args.rounds):
        for m in modes:
            out = bench_once(cfgs[m], args.seconds)
            rates[m].append(out["agent_steps_per_s"])
            print(json.dumps({**out, "round": r}) if args.json else f"round {r + 1}: {line(out)}", flush=True)
    median = {m: statistics.median(v) for m, v in rates.items()}
    if args.json:
        print(
            json.dumps(
                {
                    "modes": modes,
                    "rounds": args.rounds,
                    "median_agent_steps_per_s": median,
                    "vs_shared": {m: round(v / median["shared"], 3) for m, v in median.items()}
                    if "shared" in median
                    else None,
                }
            )
        )
        return 0
    limits = {m: limit(cfgs[m]) for m in modes}
    head = (
        f"{'mode':<8} {'method':<11} "
        + " ".join(f"{f'round {r + 1}':>8}" for r in range(args.rounds))
        + f" {'median':>8}"
        + ("  vs ISM-Shared" if "shared" in median else "")
        + "  limit: 1 core / all cores"
    )
    print("\nagent steps/s end to end (" + f"{args.seconds:g} s each, rounds alternate the modes)")
    print(head)
    print("-" * len(head))
    for m in modes:
        vs = f"  {median[m] / median['shared']:>13.2f}" if "shared" in median else ""
        print(
            f"{m:<8} {METHODS[m].label:<11} " + " ".join(f"{v:>8.0f}" for v in rates[m]) + f" {median[m]:>8.0f}{vs}"
            f"  {limits[m]['limit_1_core']:>7,} / {limits[m]['limit_all_cores']:,}"
        )
    return 0


# ----------------------------------------------------------------------------- old against new


def _side_commands(baseline: str) -> dict[str, list[str]]:
    import sys

    from ism_lab.bench.profile import old_python

    return {"old": [old_python(baseline), "-m", "ism_lab"], "new": [sys.executable, "-m", "ism_lab"]}


def _bench_flags(args, mode: str | None, encoder: str | None) -> list[str]:
    flags = ["bench", "train", "--json", "--seconds", f"{args.seconds:g}"]
    for flag in ("config", "layout", "robots", "device"):
        if getattr(args, flag) is not None:
            flags += [f"--{flag}", str(getattr(args, flag))]
    for item in args.set_items or []:
        flags += ["--set", item]
    if mode is not None:
        flags += ["--mode", mode]
    if encoder is not None:
        flags += ["--set", f"ppo.encoder={encoder}"]
    return flags


def _run_side(command: list[str], cwd: str) -> dict:
    import subprocess

    from ism_lab.errors import UserError

    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    rows = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not rows:
        raise UserError(f"{' '.join(command)} failed (exit {done.returncode}): {done.stderr.strip()[-800:]}")
    return json.loads(rows[-1])


def before_after(args) -> int:
    """Each (mode, encoder) with the old code and the new, alternating, --rounds times."""
    import statistics
    from pathlib import Path

    from ism_lab.bench.limit import limit
    from ism_lab.config import load_experiment
    from ism_lab.errors import UserError
    from ism_lab.experiment_flags import experiment_overrides

    if args.rounds < 1:
        raise UserError(f"--rounds must be at least 1 (got {args.rounds})")
    if args.mode is not None and args.modes:
        raise UserError("give either --mode or --modes, not both")
    sides = _side_commands(args.baseline)
    modes = args.modes or [args.mode]
    encoders = args.encoders or [None]
    configs = [(m, e) for e in encoders for m in modes]
    base = experiment_overrides(argparse_without(args, "mode"))
    cfgs = {
        c: load_experiment(
            args.config,
            overrides={**base, **({"mode": c[0]} if c[0] else {}), **({"ppo.encoder": c[1]} if c[1] else {})},
        )
        for c in configs
    }
    here = str(Path.cwd())
    rates: dict[tuple[str, str], dict[str, list[float]]] = {c: {"old": [], "new": []} for c in configs}
    print(
        f"old: {args.baseline} ({sides['old'][0]}), new: this checkout ({sides['new'][0]}); "
        f"{args.seconds:g} s per figure, {args.rounds} round(s), alternating",
        flush=True,
    )
    for r in range(args.rounds):
        for c in configs:
            order = ("old", "new") if r % 2 == 0 else ("new", "old")
            for side in order:
                out = _run_side(sides[side] + _bench_flags(args, *c), here)
                rates[c][side].append(out["agent_steps_per_s"])
                label = f"{cfgs[c].mode} {cfgs[c].ppo.encoder}"
                if args.json:
                    print(json.dumps({"round": r, "side": side, "config": label, **out}), flush=True)
                else:
                    print(f"round {r + 1} {side}: {label}: {out['agent_steps_per_s']:.0f} agent steps/s", flush=True)
    head = (
        f"{'config':<16} {'old':>8} {'new':>8} {'new/old':>8}   old, new per round"
        f"{'':>{max(0, 16 * args.rounds - 18)}}  limit: 1 core / all cores"
    )
    print(f"\nagent steps/s end to end, medians of {args.rounds} round(s) ({args.seconds:g} s each)")
    print(head)
    print("-" * len(head))
    summary = []
    for c in configs:
        old, new = statistics.median(rates[c]["old"]), statistics.median(rates[c]["new"])
        lim = limit(cfgs[c])
        label = f"{cfgs[c].mode} {cfgs[c].ppo.encoder}"
        pairs = " ".join(f"{o:.0f},{n:.0f}" for o, n in zip(rates[c]["old"], rates[c]["new"]))
        print(
            f"{label:<16} {old:>8.0f} {new:>8.0f} {new / old:>7.2f}x   {pairs:<{max(18, 16 * args.rounds)}}"
            f"  {lim['limit_1_core']:>7,} / {lim['limit_all_cores']:,}"
        )
        summary.append(
            {
                "config": label,
                "old": old,
                "new": new,
                "ratio": round(new / old, 3),
                "limit_1_core": lim["limit_1_core"],
                "limit_all_cores": lim["limit_all_cores"],
            }
        )
    if args.json:
        print(json.dumps({"before_after": summary}))
    return 0


def argparse_without(args, *names):
    """A copy of the parsed flags with `names` unset (the modes and encoders vary per figure)."""
    import argparse

    return argparse.Namespace(**{**vars(args), **{n: None for n in names}})
