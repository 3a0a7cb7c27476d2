"""`ism-lab bench profile` (also `bench train --profile`): where one agent step's time goes
in real training, and how far that is from the machine's limit.

It builds the run's own Trainer (worlds, network, optimiser, buffer) in a temporary run
folder, trains one update to warm up, then `--updates` more through the same
`Collector.collect` and `ppo_update` the trainer calls, with timers wrapped around the
parts they call (nothing in the training code knows it is measured). Each part's own
time, without the parts inside it, per agent step:

    env: world step        BatchWorld.step: physics, pickups, laser, rewards
    env: observations      BatchEnv.observe: the local grids, the own state, the ISM (the hub)
    env: the rest          the rest of BatchEnv.step: checks, episode records, resets
    acting                 the network's forward and the sampling (and bootstrap values)
    collect: copies        the rest of collect: observations, actions, rewards in and out
    GAE                    advantages and returns
    update: forward        the network's forward on each minibatch
    update: backward       loss.backward()
    update: optimiser      gradient clipping and Adam's step
    update: copies, loss   the rest of ppo_update: gathers, the loss, statistics

then the multiply-adds per agent step of acting and of the update, the rates this core
measures (a matmul, and each of the network's layers at the minibatch's shape), and the
limit line (`ism_lab/bench/limit.py`). The annealed values are held at their initial
values (they change no cost).

`--baseline DIR` profiles DIR's code too (a checkout with its own venv, e.g. main before
a change), alternating with this one, and prints both side by side. For that this file
also runs as a script under the other venv (`python ism_lab/bench/profile.py`), where it
uses only what every version has (Trainer, Collector.collect, ppo_update).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, ParamSpec, TypeVar

if TYPE_CHECKING:
    from ism_lab.rl.rollout import Collector

PHASES = (
    "env: world step",
    "env: observations",
    "env: the rest",
    "acting",
    "collect: copies",
    "GAE",
    "update: forward",
    "update: backward",
    "update: optimiser",
    "update: copies, loss",
)


P = ParamSpec("P")
R = TypeVar("R")


class _Timers:
    """Exclusive timing of nested calls: each call books its own time less that of the
    timed calls inside it (a stack of open calls)."""

    def __init__(self, timer):
        self.timer = timer
        self.seconds = {k: 0.0 for k in PHASES}
        self._stack: list[list] = []  # [name, start, seconds of timed calls inside]

    def enter(self, name: str) -> None:
        self._stack.append([name, self.timer(), 0.0])

    def leave(self) -> None:
        name, start, inner = self._stack.pop()
        dt = self.timer() - start
        self.seconds[name] += dt - inner
        if self._stack:
            self._stack[-1][2] += dt

    def wrap(self, name: str, fn: Callable[P, R]) -> Callable[P, R]:
        def timed(*args: P.args, **kwargs: P.kwargs) -> R:
            self.enter(name)
            try:
                return fn(*args, **kwargs)
            finally:
                self.leave()

        return timed


def time_phases(
    overrides: dict, updates: int = 3, device: str | None = None, cpu_time: bool = False, config: str | None = None
) -> dict:
    """Train the experiment (`config` with `overrides`) for 1 + `updates` updates in a
    temporary run folder, timing every phase (process CPU time with `cpu_time`)."""
    import torch

    import ism_lab.rl.update as update_module
    from ism_lab.config import load_experiment
    from ism_lab.errors import UserError
    from ism_lab.rl.rollout import EpisodeLog
    from ism_lab.rl.runs import RunDir
    from ism_lab.rl.trainer import Trainer, set_threads

    cfg = load_experiment(config, overrides=overrides)
    set_threads(cfg.ppo.torch_threads)
    timer = time.process_time if cpu_time else time.perf_counter
    with tempfile.TemporaryDirectory(prefix="ism-lab-profile-") as tmp:
        run = RunDir("profile", root=tmp)
        run.create(cfg.model_dump(mode="json"))
        trainer = Trainer(cfg, run, device=device)
        if getattr(trainer.pc, "pipeline", "sync") != "sync":
            raise UserError(
                "bench profile times the sync pipeline's phases one after another: "
                "run it with ppo.pipeline=sync (async overlaps them in two processes)"
            )
        # the sync pipeline's collector; code from before the pipelines (main at 91c82b4,
        # the --baseline of issue 27) held it as trainer.collector
        pipeline = getattr(trainer, "pipeline", None)
        col: Collector = pipeline.collector if pipeline is not None else getattr(trainer, "collector")  # noqa: B009  (not on this Trainer)
        pc, env = trainer.pc, trainer.env

        def one_update(t=None):
            col.log = EpisodeLog()
            (t.wrap("collect: copies", col.collect) if t else col.collect)(trainer.buf)
            (t.wrap("update: copies, loss", update_module.ppo_update) if t else update_module.ppo_update)(
                trainer.net, trainer.optimizer, col.dist, trainer.value_norm, trainer.buf, pc, pc.epsilon, pc.beta
            )

        one_update()  # warm-up: first calls, allocator, caches
        t = _Timers(timer)
        saved_backward, saved_clip, saved_gae = (
            torch.Tensor.backward,
            torch.nn.utils.clip_grad_norm_,
            update_module.compute_gae,
        )
        env.step = t.wrap("env: the rest", env.step)
        env.world.step = t.wrap("env: world step", env.world.step)
        env.observe = t.wrap("env: observations", env.observe)
        # timing wrappers on this run's own objects, on purpose (the same calls, timed)
        col._act = t.wrap("acting", col._act)  # type: ignore[method-assign]  # timed on purpose
        col.value = t.wrap("acting", col.value)  # type: ignore[method-assign]  # timed on purpose
        trainer.optimizer.step = t.wrap("update: optimiser", trainer.optimizer.step)  # type: ignore[method-assign]  # timed on purpose
        torch.Tensor.backward = t.wrap("update: backward", saved_backward)  # type: ignore[method-assign]  # timed on purpose, restored below
        torch.nn.utils.clip_grad_norm_ = t.wrap("update: optimiser", saved_clip)
        update_module.compute_gae = t.wrap("GAE", saved_gae)
        # the update's forwards (acting's run in inference mode and are acting's)
        learning = lambda: torch.is_grad_enabled() and not torch.is_inference_mode_enabled()  # noqa: E731
        hooks = [
            trainer.net.register_forward_pre_hook(lambda m, a: t.enter("update: forward") if learning() else None),
            trainer.net.register_forward_hook(lambda m, a, o: t.leave() if learning() else None),
        ]
        try:
            t0 = timer()
            for _ in range(updates):
                one_update(t)
            if trainer.dev.type == "cuda":
                torch.cuda.synchronize()
            total = timer() - t0
        finally:
            torch.Tensor.backward = saved_backward  # type: ignore[method-assign]  # the timing wrapper undone
            torch.nn.utils.clip_grad_norm_ = saved_clip
            update_module.compute_gae = saved_gae
            for h in hooks:
                h.remove()
        steps = updates * trainer.batch_steps
        out = {
            "mode": cfg.mode,
            "layout": cfg.layout,
            "encoder": pc.encoder,
            "n_robots": cfg.world.n_robots,
            "n_envs": trainer.n_envs,
            "updates": updates,
            "batch_steps": trainer.batch_steps,
            "device": str(trainer.dev),
            "torch_threads": torch.get_num_threads(),
            "clock": "process CPU time" if cpu_time else "wall time",
            "agent_steps_per_s": round(steps / total, 1),
            "us_per_agent_step": {k: round(v / steps * 1e6, 3) for k, v in t.seconds.items()},
            "us_per_agent_step_total": round(total / steps * 1e6, 3),
        }
        trainer.close("stopped")
    return out


def profile_config(
    cfg_overrides: dict, updates: int = 3, device: str | None = None, cpu_time: bool = False, config: str | None = None
) -> dict:
    """The phases and, beside them, the multiply-adds, the measured rates and the limit."""
    from ism_lab.bench.limit import limit
    from ism_lab.config import load_experiment

    out = time_phases(cfg_overrides, updates, device, cpu_time, config)
    out.update(limit(load_experiment(config, overrides=cfg_overrides), with_layers=True))
    return out


def phases_table(profiles: list[tuple[str, dict]]) -> list[str]:
    """The phases of one or more profiles, side by side (us per agent step and share)."""
    head = f"{'per agent step':<22}" + "".join(f" {label:>16}" for label, _ in profiles)
    lines = [head, "-" * len(head)]
    for k in PHASES:
        cells = "".join(
            f" {p['us_per_agent_step'][k]:>8.2f} us {p['us_per_agent_step'][k] / p['us_per_agent_step_total']:>4.0%}"
            for _, p in profiles
        )
        lines.append(f"  {k:<20}{cells}")
    lines.append(f"  {'total':<20}" + "".join(f" {p['us_per_agent_step_total']:>8.2f} us     " for _, p in profiles))
    lines.append(f"  {'= agent steps/s':<20}" + "".join(f" {p['agent_steps_per_s']:>16,.0f}" for _, p in profiles))
    return lines


def limit_lines(p: dict) -> list[str]:
    n = p["cores"]
    lines = [
        f"multiply-adds per agent step: acting {p['macs_acting']:,}, update {p['macs_update']:,} "
        f"(num_epoch x forward + backward), total {p['macs_per_step']:,}",
        f"measured rate: matmul 1024^3 {p['matmul_gmacs_1']:.1f} GMAC/s on 1 thread, "
        f"{p[f'matmul_gmacs_{n}']:.1f} on {n}; the network's layers at minibatch shape, 1 thread "
        "(forward / forward + backward):",
    ]
    for r in p["layers"]:
        lines.append(
            f"  {r['layer']:<28} {r['kind']:<6} {r['out']:<22} {r['macs']:>8,} MAC/sample "
            f"{r['forward_gmacs']:>6.1f} / {r['train_gmacs']:>5.1f} GMAC/s"
        )
    lim1, limn, liml = p["limit_1_core"], p["limit_all_cores"], p["limit_layers_1_core"]
    lines.append(
        f"limit: {lim1:,} agent steps/s on 1 core, {limn:,} on {n} (every multiply-add at the matmul "
        f"rate); {liml:,} on 1 core at the layers' own rates; measured {p['agent_steps_per_s']:,.0f} "
        f"= {p['agent_steps_per_s'] / lim1:.0%} of the 1-core limit"
    )
    return lines


def title(p: dict) -> str:
    return (
        f"profile: {p['mode']} {p['layout']}, {p['encoder']} encoder, {p['n_robots']} robots x {p['n_envs']} "
        f"worlds, {p['updates']} updates of {p['batch_steps']} agent steps, {p['device']}, "
        f"{p['torch_threads']} thread(s), {p['clock']}"
    )


def run_profile(args, overrides: dict) -> int:
    from ism_lab.errors import UserError

    if args.updates < 1:
        raise UserError("--updates must be at least 1")
    if args.baseline:
        return profile_before_after(args, overrides)
    p = profile_config(overrides, args.updates, getattr(args, "device", None), args.cpu_time, args.config)
    print(json.dumps(p) if args.json else "\n".join([title(p), *phases_table([("this code", p)]), *limit_lines(p)]))
    return 0


def old_python(baseline: str) -> str:
    """The interpreter of an old checkout's own venv (where its code is installed)."""
    from pathlib import Path

    from ism_lab.errors import UserError

    old = Path(baseline).expanduser() / ".venv" / "bin" / "python"
    if not old.is_file():
        raise UserError(
            f"--baseline {baseline}: no {old}; give a checkout with its own venv (bash scripts/setup.sh there)"
        )
    return str(old)


def profile_before_after(args, overrides: dict) -> int:
    """The phases with DIR's code and with this one, alternating, --rounds times (each in
    its own process); the table of the medians, side by side."""
    import statistics
    import subprocess
    from pathlib import Path

    from ism_lab.bench.limit import limit
    from ism_lab.config import load_experiment
    from ism_lab.errors import UserError

    request = json.dumps(
        {
            "overrides": overrides,
            "updates": args.updates,
            "device": getattr(args, "device", None),
            "cpu_time": args.cpu_time,
            "config": args.config,
        }
    )
    sides = {"old": old_python(args.baseline), "new": sys.executable}
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for r in range(max(1, args.rounds)):
        for side in ("old", "new") if r % 2 == 0 else ("new", "old"):
            # run as a script from a neutral folder, so each side imports its own ism_lab
            here = str(Path(__file__).resolve())
            code = (
                f"import runpy, sys; sys.argv = [{here!r}, {request!r}]; runpy.run_path({here!r}, run_name='__main__')"
            )
            done = subprocess.run([sides[side], "-c", code], capture_output=True, text=True, cwd=tempfile.gettempdir())
            if done.returncode != 0:
                raise UserError(f"the {side} side's profile failed: {done.stderr.strip()[-800:]}")
            runs[side].append(json.loads(done.stdout.strip().splitlines()[-1]))
            print(f"round {r + 1} {side}: {runs[side][-1]['agent_steps_per_s']:,.0f} agent steps/s", flush=True)

    def median(ps: list[dict]) -> dict:
        out = dict(ps[0])
        out["us_per_agent_step"] = {k: statistics.median(p["us_per_agent_step"][k] for p in ps) for k in PHASES}
        out["us_per_agent_step_total"] = statistics.median(p["us_per_agent_step_total"] for p in ps)
        out["agent_steps_per_s"] = statistics.median(p["agent_steps_per_s"] for p in ps)
        return out

    old, new = median(runs["old"]), median(runs["new"])
    new.update(limit(load_experiment(args.config, overrides=overrides), with_layers=True))
    if args.json:
        print(json.dumps({"old": old, "new": new}))
        return 0
    print(
        "\n".join(
            [
                title(new) + f"; medians of {len(runs['new'])} round(s)",
                *phases_table([(f"old ({Path(args.baseline).name})", old), ("new", new)]),
                f"  {'new / old':<20} {new['agent_steps_per_s'] / old['agent_steps_per_s']:>16.2f}x",
                *limit_lines(new),
            ]
        )
    )
    return 0


if __name__ == "__main__":  # the other side of --baseline: timings only, as JSON
    req = json.loads(sys.argv[1])
    print(json.dumps(time_phases(req["overrides"], req["updates"], req["device"], req["cpu_time"], req["config"])))
