"""`ism-lab bench benchmarl`: BenchMARL's MAPPO on our worlds beside our own PPO, in one
process, same machine, same run, in agent steps per second (robot decisions summed over
robots and worlds; BenchMARL's "frames" are world steps, so a frame is n_robots agent
steps). Both sides end to end: collection and updates, from the first collection on
(construction before it not counted). docs/BENCHMARL.md says how the two MAPPOs differ.

Profiles for BenchMARL (its MAPPO, its MLPs and losses either way):
    matched   our rollout and update schedule: the experiment's worlds x time horizon
              (40 x 64 = 2560 world steps = 10240 agent steps per iteration), num_epoch
              (3) passes of minibatches of batch_size agent samples (1024 = 256 world
              steps of 4 robots): the same number of gradient steps per sample as ours
    defaults  BenchMARL's base experiment untouched: 10 worlds, 6000 world steps per
              iteration, 45 passes of minibatches of 400 world steps (675 gradient steps
              per iteration: an iteration takes minutes on 2 cores)

Needs the optional extra: pip install -e ".[benchmarl]" (bash scripts/setup.sh --benchmarl).
"""

from __future__ import annotations

import json
import tempfile
import time
import warnings

from ism_lab.experiment_flags import add_config_arg, add_set_arg

PROFILES = ("matched", "defaults")
INSTALL = 'pip install -e ".[benchmarl]" (or bash scripts/setup.sh --benchmarl)'


def add_benchmarl_bench_args(p) -> None:
    add_config_arg(p)
    p.add_argument("--layout", default=None, help="layout (default: the config's, open)")
    p.add_argument(
        "--modes",
        nargs="+",
        default=["local", "shared"],
        metavar="MODE",
        help="observation modes, each measured on both sides (default: local shared)",
    )
    p.add_argument("--robots", type=int, default=None, metavar="N", help="robots per team (default: the config's)")
    p.add_argument(
        "--profile",
        choices=PROFILES,
        default="matched",
        help="BenchMARL's rollout and minibatching: matched to ours (default) or its own defaults",
    )
    p.add_argument(
        "--iters",
        type=int,
        default=8,
        metavar="N",
        help="BenchMARL iterations (collection + update) per mode (default 8: about 20 s with "
        "--profile matched on 2 cores)",
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=20.0,
        metavar="S",
        help="our trainer's time per mode, in whole updates (default 20)",
    )
    add_set_arg(
        p, "any experiment key, e.g. --set ppo.torch_threads=2 (repeatable); torch_threads sets both sides' threads"
    )
    p.add_argument(
        "--pettingzoo",
        action="store_true",
        help="also: the simulator alone behind TorchRL, native (this env) against TorchRL's "
        "PettingZoo wrapper over parallel_env, random actions",
    )
    p.add_argument("--json", action="store_true", help="one JSON object per line")


def require() -> dict:
    """The versions of the extra's packages, or one clear message naming the install."""
    import importlib.metadata

    from ism_lab.errors import UserError

    try:
        import benchmarl  # noqa: F401
        import tensordict  # noqa: F401
        import torchrl  # noqa: F401
    except ImportError as exc:
        raise UserError(f"bench benchmarl needs BenchMARL, an optional extra ({exc}): {INSTALL}") from None
    return {name: importlib.metadata.version(name) for name in ("benchmarl", "torchrl", "tensordict", "torch")}


def profile_settings(profile: str, cfg) -> dict:
    """BenchMARL ExperimentConfig fields for a profile (our experiment `cfg` for matched)."""
    if profile == "defaults":
        return {}
    n = cfg.world.n_robots
    n_envs, horizon = cfg.ppo.envs_for(n), cfg.ppo.time_horizon
    return {
        "on_policy_n_envs_per_worker": n_envs,
        "on_policy_collected_frames_per_batch": n_envs * horizon,
        "on_policy_minibatch_size": max(1, cfg.ppo.batch_size // n),
        "on_policy_n_minibatch_iters": cfg.ppo.num_epoch,
    }


def benchmarl_side(cfg, task_config: dict, mode: str, profile: str, iters: int, threads: int) -> dict:
    """BenchMARL's MAPPO for `iters` iterations on the task of our experiment `cfg`."""
    import torch

    from ism_lab.errors import UserError
    from ism_lab.integrations.benchmarl_task import GROUP, IsmLabTask, Recorder, mappo_experiment

    torch.set_num_threads(threads)
    if cfg.layout.upper() not in IsmLabTask.__members__:
        raise UserError(
            f"bench benchmarl takes a named layout ({', '.join(m.lower() for m in IsmLabTask.__members__)}), "
            f"not {cfg.layout!r}"
        )
    # BenchMARL's Task is an Enum, which mypy cannot see through BenchMARL's missing annotations
    task = IsmLabTask[cfg.layout.upper()].get_task({**task_config, "mode": mode})  # type: ignore[misc]
    settings = profile_settings(profile, cfg)
    timer = Recorder()
    with tempfile.TemporaryDirectory(prefix="ism-lab-benchmarl-") as folder, warnings.catch_warnings():
        # expected here: episodes (1000 decisions) outlast an iteration; TorchRL's notice
        # that BenchMARL's SyncDataCollector is deprecated
        warnings.filterwarnings("ignore", message="No episode terminated", category=UserWarning)
        warnings.filterwarnings("ignore", message="SyncDataCollector has been deprecated", category=DeprecationWarning)
        experiment = mappo_experiment(
            task, folder, max_iters=iters, seed=cfg.seed, callbacks=[timer], experiment=settings
        )
        t0 = time.perf_counter()
        experiment.run()
        seconds = time.perf_counter() - t0
    n = cfg.world.n_robots
    loss = experiment.losses[GROUP]
    params = {
        f"{part}_params": sum(p.numel() for p in getattr(loss, f"{part}_network_params").values(True, True))
        for part in ("actor", "critic")
    }
    collect = sum(c - (t0 if i == 0 else timer.trained[i - 1]) for i, c in enumerate(timer.collected))
    ec = experiment.config
    return {
        "side": "benchmarl_mappo",
        "mode": mode,
        "profile": profile,
        "n_robots": n,
        "agent_steps_per_s": round(timer.frames * n / seconds, 1),
        "agent_steps": timer.frames * n,
        "seconds": round(seconds, 2),
        "iterations": experiment.n_iters_performed,
        "n_envs": ec.on_policy_n_envs_per_worker,
        "batch_agent_steps": ec.on_policy_collected_frames_per_batch * n,
        "minibatch_agent_steps": ec.on_policy_minibatch_size * n,
        "epochs": ec.on_policy_n_minibatch_iters,
        "collect_s": round(collect, 2),
        "update_s": round(seconds - collect, 2),
        **params,
        "torch_threads": torch.get_num_threads(),
    }


def ours_side(cfg, mode: str, seconds: float) -> dict:
    import torch

    from ism_lab.env import ACTION_NVEC, observation_layout
    from ism_lab.rl.networks import ActorCritic
    from ism_lab.rl.ppo import train
    from ism_lab.rl.runs import RunDir

    cfg = cfg.model_copy(update={"mode": mode})
    with tempfile.TemporaryDirectory(prefix="ism-lab-bench-") as tmp:
        run = RunDir("bench", root=tmp)
        run.create(cfg.model_dump(mode="json"))
        result = train(cfg, run, progress=False, time_limit=seconds)
    session = result["session"]
    net = ActorCritic.for_env(cfg.ppo, observation_layout(cfg.world, cfg.ism, mode), ACTION_NVEC.tolist())
    return {
        "side": "ism_lab_ppo",
        "mode": mode,
        "n_robots": cfg.world.n_robots,
        "agent_steps_per_s": round(result["steps_per_s"], 1),
        "agent_steps": result["steps"],
        "seconds": result["wall_time"],
        "iterations": result["updates"],
        "n_envs": result["n_envs"],
        "batch_agent_steps": result["batch_steps"],
        "minibatch_agent_steps": cfg.ppo.batch_size,
        "epochs": cfg.ppo.num_epoch,
        "collect_s": round(session["collect_s"], 2),
        "update_s": round(session["update_s"], 2),
        "encoder": cfg.ppo.encoder,
        "params": sum(p.numel() for p in net.parameters()),
        "torch_threads": torch.get_num_threads(),
    }


def pettingzoo_side(cfg, mode: str, seconds: float, threads: int) -> list[dict]:
    """The simulator alone behind TorchRL, random actions: our native batched env against
    TorchRL's PettingZoo wrapper around `parallel_env` (one world per env)."""
    import torch
    from torchrl.envs import PettingZooWrapper

    from ism_lab.env.parallel import IsmParallelEnv
    from ism_lab.env.torchrl_env import make_torchrl_env

    torch.set_num_threads(threads)
    n = cfg.world.n_robots
    n_envs = cfg.ppo.envs_for(n)

    def rate(env, worlds: int) -> float:
        td, steps = env.reset(), 0
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            td = env.rand_action(td)
            _, td = env.step_and_maybe_reset(td)
            steps += 1
        return round(steps * worlds * n / (time.perf_counter() - start), 1)

    native = make_torchrl_env(cfg, n_envs=n_envs, mode=mode)
    wrapped = PettingZooWrapper(
        IsmParallelEnv(cfg.world, cfg.ism, layout=cfg.layout, n_robots=n, mode=mode, seed=cfg.seed, comm=cfg.comm)
    )
    return [
        {"side": "torchrl_native_env", "mode": mode, "n_envs": n_envs, "agent_steps_per_s": rate(native, n_envs)},
        {"side": "torchrl_pettingzoo_wrapper", "mode": mode, "n_envs": 1, "agent_steps_per_s": rate(wrapped, 1)},
    ]


def run_benchmarl_bench(args) -> int:
    from ism_lab.config import MODES, load_experiment
    from ism_lab.errors import UserError
    from ism_lab.experiment_flags import experiment_overrides

    versions = require()
    bad = [m for m in args.modes if m not in MODES]
    if bad:
        raise UserError(f"unknown mode {bad[0]!r}; use one of: {', '.join(MODES)}")
    if args.iters < 1 or args.seconds <= 0:
        raise UserError("--iters must be at least 1 and --seconds positive")
    overrides = experiment_overrides(args)
    cfg = load_experiment(args.config, overrides=overrides)
    # what the BenchMARL task rebuilds the same experiment from (a plain dict it can pickle)
    task_config = {"config": args.config, "overrides": {k: v for k, v in overrides.items() if k != "layout"}}
    threads = cfg.ppo.torch_threads or 1
    rows = []
    emit = (lambda row: print(json.dumps(row), flush=True)) if args.json else _print_row
    if not args.json:
        print(
            f"{cfg.layout}, {cfg.world.n_robots} robots, torch {versions['torch']} ({threads} thread(s)); "
            f"BenchMARL {versions['benchmarl']}, TorchRL {versions['torchrl']}, TensorDict "
            f"{versions['tensordict']}; BenchMARL profile: {args.profile}",
            flush=True,
        )
    for mode in args.modes:
        for row in (
            benchmarl_side(cfg, task_config, mode, args.profile, args.iters, threads),
            ours_side(cfg, mode, args.seconds),
        ):
            rows.append(row)
            emit(row)
        if not args.json:
            bm, ours = rows[-2]["agent_steps_per_s"], rows[-1]["agent_steps_per_s"]
            print(f"  {mode}: ours / BenchMARL's MAPPO = {ours / max(bm, 1e-9):.1f}x", flush=True)
    if args.pettingzoo:
        for mode in args.modes:
            for row in pettingzoo_side(cfg, mode, min(args.seconds, 5.0), threads):
                emit(row)
    return 0


def _print_row(row: dict) -> None:
    if row["side"].startswith("torchrl_"):
        print(
            f"{row['side']:<26} {row['mode']:<6} {row['n_envs']:>3} worlds: {row['agent_steps_per_s']:>8.0f} "
            "agent steps/s (simulator behind TorchRL, random actions)",
            flush=True,
        )
        return
    extra = (
        f"profile {row['profile']}, actor {row['actor_params']} + critic {row['critic_params']} params"
        if "profile" in row
        else f"encoder {row['encoder']}, {row['params']} params"
    )
    print(
        f"{row['side']:<16} {row['mode']:<6} {row['agent_steps_per_s']:>7.0f} agent steps/s ({row['agent_steps']} "
        f"in {row['seconds']:.1f} s, {row['iterations']} updates of {row['batch_agent_steps']} agent steps from "
        f"{row['n_envs']} worlds, {row['epochs']} epochs of minibatch {row['minibatch_agent_steps']}; collect "
        f"{row['collect_s']:.1f} s, update {row['update_s']:.1f} s; {extra})",
        flush=True,
    )
