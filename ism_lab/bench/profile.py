"""`ism-lab bench profile` (also `bench train --profile`): where one agent step's time goes
in real training, and how far that is from the machine's limit.

It builds the run's own Trainer (worlds, network, optimiser, buffer) in a temporary run
folder, trains one update to warm up, then `--updates` more through the same
`Collector.collect` and `ppo_update` the trainer calls, with a lap clock
(`ism_lab/rl/phases.py`) that each of them marks as it goes. Printed per agent step:

    env: world step        BatchWorld.step: physics, pickups, laser, rewards
    env: observations      BatchEnv.observe: the local grids, the own state, the ISM (the hub)
    env: the rest          BatchEnv.step's checks, the episode records, resets
    acting                 the network's forward and the sampling (and bootstrap values)
    collect: copies        observations, actions, rewards into the buffer and back out
    GAE                    advantages and returns
    update: copies         flattening, value normalisation, each minibatch's gather, statistics
    update: forward        the network on the minibatch and the loss
    update: backward       loss.backward()
    update: optimiser      gradient clipping and Adam

then the multiply-adds per agent step of acting and of the update, the rates this core
measures (a matmul, and each of the network's layers at the minibatch's shape), and the
limit line (`ism_lab/bench/limit.py`). The annealed values are held at their initial
values (they change no cost).
"""

from __future__ import annotations

import json
import tempfile
import time

PHASES = ("env: world step", "env: observations", "env: the rest", "acting", "collect: copies", "GAE",
          "update: copies", "update: forward", "update: backward", "update: optimiser")


def profile_config(cfg, updates: int = 3, device: str | None = None, cpu_time: bool = False) -> dict:
    """Train `cfg` for 1 + `updates` updates in a temporary run folder, timing every phase
    (in this process's CPU time with `cpu_time`, else in wall time)."""
    from ism_lab.bench.limit import limit
    from ism_lab.rl.phases import PhaseClock
    from ism_lab.rl.rollout import EpisodeLog
    from ism_lab.rl.runs import RunDir
    from ism_lab.rl.trainer import Trainer, set_threads
    from ism_lab.rl.update import ppo_update

    import torch

    set_threads(cfg.ppo.torch_threads)
    with tempfile.TemporaryDirectory(prefix="ism-lab-profile-") as tmp:
        run = RunDir("profile", root=tmp)
        run.create(cfg.model_dump(mode="json"))
        trainer = Trainer(cfg, run, device=device)
        pc = trainer.pc

        def one_update(clock=None):
            trainer.collector.log = EpisodeLog()
            kw = {} if clock is None else {"clock": clock}
            trainer.collector.collect(trainer.buf, **kw)
            ppo_update(trainer.net, trainer.optimizer, trainer.collector.dist, trainer.value_norm, trainer.buf, pc,
                       pc.epsilon, pc.beta, **kw)

        one_update()  # warm-up: first calls, allocator, caches
        timer = time.process_time if cpu_time else time.perf_counter
        clock = PhaseClock(timer)
        env = trainer.env
        env.world.step = clock.timed("env: world step", env.world.step)
        env.observe = clock.timed("env: observations", env.observe)
        t0 = timer()
        for _ in range(updates):
            one_update(clock)
        if trainer.dev.type == "cuda":
            torch.cuda.synchronize()
        wall = timer() - t0
        steps = updates * trainer.batch_steps
        out = {"mode": cfg.mode, "layout": cfg.layout, "encoder": pc.encoder, "n_robots": cfg.world.n_robots,
               "n_envs": trainer.n_envs, "updates": updates, "batch_steps": trainer.batch_steps,
               "device": str(trainer.dev), "torch_threads": torch.get_num_threads(),
               "clock": "process CPU time" if cpu_time else "wall time",
               "agent_steps_per_s": round(steps / wall, 1),
               "us_per_agent_step": {k: round(clock.seconds.get(k, 0.0) / steps * 1e6, 3) for k in PHASES},
               "us_per_agent_step_total": round(wall / steps * 1e6, 3)}
        trainer.close("stopped")
    out.update(limit(cfg, with_layers=True))
    return out


def profile_text(p: dict) -> str:
    total = p["us_per_agent_step_total"]
    lines = [f"profile: {p['mode']} {p['layout']}, {p['encoder']} encoder, {p['n_robots']} robots x {p['n_envs']} "
             f"worlds, {p['updates']} updates of {p['batch_steps']} agent steps, {p['device']}, "
             f"{p['torch_threads']} thread(s), {p['clock']}",
             f"{'per agent step':<22} {'us':>8} {'share':>6}"]
    for k, us in p["us_per_agent_step"].items():
        lines.append(f"  {k:<20} {us:>8.2f} {us / total:>6.0%}")
    unbooked = total - sum(p["us_per_agent_step"].values())
    lines.append(f"  {'(not booked)':<20} {unbooked:>8.2f} {unbooked / total:>6.0%}")
    lines.append(f"  {'total':<20} {total:>8.2f}   = {p['agent_steps_per_s']:,.0f} agent steps/s")
    lines.append(f"multiply-adds per agent step: acting {p['macs_acting']:,}, update {p['macs_update']:,} "
                 f"(num_epoch x forward + backward), total {p['macs_per_step']:,}")
    n = p["cores"]
    lines.append(f"measured rate: matmul 1024^3 {p['matmul_gmacs_1']:.1f} GMAC/s on 1 thread, "
                 f"{p[f'matmul_gmacs_{n}']:.1f} on {n}; the network's layers at minibatch shape, 1 thread "
                 "(forward / forward + backward):")
    for r in p["layers"]:
        lines.append(f"  {r['layer']:<28} {r['kind']:<6} {r['out']:<22} {r['macs']:>8,} MAC/sample "
                     f"{r['forward_gmacs']:>6.1f} / {r['train_gmacs']:>5.1f} GMAC/s")
    lim1, limn, liml = p["limit_1_core"], p["limit_all_cores"], p["limit_layers_1_core"]
    lines.append(f"limit: {lim1:,} agent steps/s on 1 core, {limn:,} on {n} (every multiply-add at the matmul "
                 f"rate); {liml:,} on 1 core at the layers' own rates; measured {p['agent_steps_per_s']:,.0f} "
                 f"= {p['agent_steps_per_s'] / lim1:.0%} of the 1-core limit")
    return "\n".join(lines)


def run_profile(cfg, args) -> int:
    from ism_lab.errors import UserError

    if args.updates < 1:
        raise UserError("--updates must be at least 1")
    p = profile_config(cfg, args.updates, device=getattr(args, "device", None), cpu_time=args.cpu_time)
    print(json.dumps(p) if args.json else profile_text(p))
    return 0
