"""PPO for a team of robots sharing one actor-critic (SPEC section 7), CleanRL-style:
read `train` from top to bottom.

    for each update:
        1. anneal learning rate, clip range and entropy coefficient (linear, as ML-Agents)
        2. collect time_horizon steps from n_envs worlds x n_robots robots   (rollout.py)
        3. GAE advantages and returns                                       (compute_gae)
        4. num_epoch passes of shuffled minibatches of the clipped objective (ppo_update)
        5. metrics row per summary window, checkpoint every checkpoint_interval

Steps are agent steps: robot decisions summed over robots and worlds (ML-Agents).
A NaN/Inf in an observation, reward, loss or gradient skips the whole update (the network
and optimiser are put back as they were before it), is logged, and so never reaches a
checkpoint.
"""

from __future__ import annotations

import copy
import math
import os
import time
from dataclasses import dataclass

import numpy as np
import torch

from ism_lab.errors import UserError
from ism_lab.ppo_config import PPOConfig
from ism_lab.rl.ctrl_c import CtrlC
from ism_lab.rl.networks import ActorCritic, MultiCategorical, same_network
from ism_lab.rl.normalise import IdentityNorm, RunningMeanStd
from ism_lab.rl.rollout import Collector, EpisodeLog, Rollout


# ----------------------------------------------------------------------------- helpers

def resolve_device(name: str | None) -> torch.device:
    name = name or "auto"
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise UserError("--device cuda: no CUDA device is available to torch here (use --device cpu or auto)")
    if name not in ("cpu", "cuda"):
        raise UserError(f"unknown device {name!r}: use auto, cpu or cuda")
    return torch.device(name)


def set_threads(n: int | None) -> None:
    """Use every core this process may run on unless the config says otherwise."""
    if n is None:
        try:
            n = len(os.sched_getaffinity(0))
        except AttributeError:
            n = os.cpu_count() or 1
    torch.set_num_threads(max(1, int(n)))


def decayed(schedule: str, initial: float, minimum: float, step: int, max_steps: int) -> float:
    """ML-Agents' DecayedValue: linear from `initial` at step 0 to `minimum` at max_steps."""
    if schedule == "constant":
        return initial
    frac = min(max(step / max_steps, 0.0), 1.0)
    return (initial - minimum) * (1.0 - frac) + minimum


def make_value_norm(cfg: PPOConfig) -> RunningMeanStd:
    return RunningMeanStd() if cfg.normalize_value else IdentityNorm()


def env_seed(seed: int, steps: int) -> int:
    """World seed for a run (steps = 0) or for a resume at `steps`: fresh, but reproducible."""
    return int(np.random.SeedSequence([seed, steps]).generate_state(1)[0])


def make_env(cfg, n_envs: int, seed: int):
    from ism_lab.env import BatchEnv

    return BatchEnv(cfg.world, cfg.ism, layout=cfg.layout, mode=cfg.mode, n_envs=n_envs,
                    n_robots=cfg.world.n_robots, seed=seed, comm=cfg.comm)


# ----------------------------------------------------------------------------- GAE

def compute_gae(buf: Rollout, gamma: float, lambd: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimation over the [T, A] rollout (real return units).
    A done at step t cuts the trace after t (its bootstrap is already in the reward)."""
    horizon = buf.rewards.shape[0]
    advantages = torch.zeros_like(buf.rewards)
    last = torch.zeros_like(buf.next_value)
    for t in reversed(range(horizon)):
        next_values = buf.next_value if t == horizon - 1 else buf.values[t + 1]
        nonterminal = 1.0 - buf.dones[t]
        delta = buf.rewards[t] + gamma * next_values * nonterminal - buf.values[t]
        last = delta + gamma * lambd * nonterminal * last
        advantages[t] = last
    return advantages, advantages + buf.values


# ----------------------------------------------------------------------------- the update

@dataclass
class UpdateStats:
    policy_loss: float
    value_loss: float
    entropy: float
    approx_kl: float
    clip_fraction: float


def ppo_update(net: ActorCritic, optimizer: torch.optim.Optimizer, dist: MultiCategorical,
               value_norm: RunningMeanStd, buf: Rollout, cfg: PPOConfig,
               clip: float, beta: float) -> UpdateStats | None:
    """num_epoch passes over the rollout in shuffled minibatches of batch_size.
    Returns None (and changes nothing the caller cannot restore) on a NaN/Inf."""
    advantages, returns = compute_gae(buf, cfg.gamma, cfg.lambd)
    if not (torch.isfinite(advantages).all() and torch.isfinite(returns).all()):
        return None

    # flatten time and agents: every robot-step is one sample
    b_obs = buf.obs.reshape(-1, buf.obs.shape[-1])
    b_actions = buf.actions.reshape(-1, buf.actions.shape[-1])
    b_logprobs = buf.logprobs.reshape(-1)
    b_advantages = advantages.reshape(-1)
    b_returns = returns.reshape(-1)
    b_values = buf.values.reshape(-1)

    # value normalisation: the critic regresses returns in running-std units
    value_norm.update(b_returns)
    b_returns_n = value_norm.normalise(b_returns)
    b_values_n = value_norm.normalise(b_values)

    n = b_obs.shape[0]
    sums = np.zeros(5)
    count = 0
    for _epoch in range(cfg.num_epoch):
        perm = torch.randperm(n, device=b_obs.device)
        for start in range(0, n, cfg.batch_size):
            idx = perm[start:start + cfg.batch_size]
            logits, new_value_n = net(b_obs[idx])
            new_logprob, entropy = dist.log_prob_entropy(logits, b_actions[idx])
            logratio = new_logprob - b_logprobs[idx]
            ratio = logratio.exp()

            mb_adv = b_advantages[idx]
            if cfg.normalize_advantage:
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)

            # clipped surrogate objective
            pg_loss = torch.max(-mb_adv * ratio, -mb_adv * torch.clamp(ratio, 1 - clip, 1 + clip)).mean()

            # value loss, clipped around the rollout's prediction (ML-Agents, CleanRL)
            target = b_returns_n[idx]
            v_loss_unclipped = (new_value_n - target) ** 2
            if cfg.clip_value_loss:
                old = b_values_n[idx]
                v_clipped = old + torch.clamp(new_value_n - old, -clip, clip)
                v_loss = torch.max(v_loss_unclipped, (v_clipped - target) ** 2).mean()
            else:
                v_loss = v_loss_unclipped.mean()

            entropy_mean = entropy.mean()
            loss = pg_loss + cfg.value_coef * v_loss - beta * entropy_mean
            if not torch.isfinite(loss):
                return None

            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.max_grad_norm)
            if not torch.isfinite(grad_norm):
                return None
            optimizer.step()

            with torch.no_grad():
                approx_kl = ((ratio - 1) - logratio).mean()
                clip_frac = ((ratio - 1.0).abs() > clip).float().mean()
            sums += [pg_loss.item(), v_loss.item(), entropy_mean.item(), approx_kl.item(), clip_frac.item()]
            count += 1
    return UpdateStats(*(sums / max(count, 1)))


# ----------------------------------------------------------------------------- training state

@dataclass
class Counters:
    steps: int = 0            # agent steps so far
    updates: int = 0
    skipped_updates: int = 0
    wall_time: float = 0.0    # seconds of training, summed over resumes
    next_summary: int = 0
    next_checkpoint: int = 0


def snapshot(net, optimizer, value_norm, counters: Counters) -> dict:
    """Everything a checkpoint holds, as deep copies of plain tensors and numbers (so
    `torch.load(weights_only=True)` can read it back and it stays valid while training
    goes on)."""
    np_state = np.random.get_state()
    return {
        "spec": net.spec(),
        "model": copy.deepcopy(net.state_dict()),
        "optimizer": copy.deepcopy(optimizer.state_dict()),
        "value_norm": value_norm.state_dict(),
        "counters": dict(vars(counters)),
        "steps": counters.steps,
        "rng": {
            "torch": torch.get_rng_state(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            # numpy's legacy global state, as tensors (ndarrays are refused by weights_only)
            "numpy": [np_state[0], torch.from_numpy(np_state[1].astype(np.int64)), *map(float, np_state[2:])],
        },
    }


def restore(state: dict, net, optimizer, value_norm, with_rng: bool) -> None:
    net.load_state_dict(state["model"])
    optimizer.load_state_dict(state["optimizer"])
    value_norm.load_state_dict(state["value_norm"])
    if with_rng:
        rng = state["rng"]
        torch.set_rng_state(rng["torch"])
        if rng.get("cuda") and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(rng["cuda"])
        name, keys, pos, has_gauss, cached = rng["numpy"]
        np.random.set_state((name, keys.numpy().astype(np.uint32), int(pos), int(has_gauss), float(cached)))


def policy_record(state: dict, meta: dict) -> dict:
    """What policy.pt holds: enough to rebuild and run the network, nothing to resume."""
    return {"spec": state["spec"], "model": state["model"], "value_norm": state["value_norm"],
            "steps": state["steps"], **meta}


# ----------------------------------------------------------------------------- train

def train(cfg, run, *, resume: bool = False, device: str | None = None, progress: bool = True,
          stop_at: int | None = None, time_limit: float | None = None,
          config_to_write: dict | None = None) -> dict:
    """Train (or resume) the run in `run` (a `ism_lab.rl.runs.RunDir` whose config.yaml is
    already written). `cfg` is the ExperimentConfig.

    stop_at / time_limit: end early, at the first update boundary past that many agent
    steps / seconds, with a checkpoint (status "stopped"; `--resume` continues it).
    config_to_write: written to the run's config.yaml once every check has passed (a
    resume that extends --steps), so a refused resume changes nothing.
    Returns the summary dict that is also written to summary.json."""
    from tqdm import tqdm

    pc: PPOConfig = cfg.ppo
    dev = resolve_device(device or pc.device)
    set_threads(pc.torch_threads)
    n_robots = cfg.world.n_robots
    n_envs = pc.envs_for(n_robots)
    horizon = pc.time_horizon
    batch_steps = n_envs * n_robots * horizon

    # seeding: torch drives actions and minibatch order, numpy is seeded for any helper that
    # uses the global generator, the worlds get their own seed
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed % 2**32)

    # a checkpoint first (on resume), so a bad run fails before anything is built or written
    ckpt = None
    if resume:
        ckpt, ckpt_path = run.load_last_checkpoint()

    env = make_env(cfg, n_envs, env_seed(cfg.seed, ckpt["steps"] if ckpt else 0))
    obs_dim, nvec = int(env.obs_dim), [int(v) for v in env.action_nvec]

    net = ActorCritic.for_env(pc, env.obs_layout, nvec).to(dev)
    optimizer = torch.optim.Adam(net.parameters(), lr=pc.learning_rate, eps=pc.adam_eps)
    value_norm = make_value_norm(pc)
    counters = Counters(next_summary=pc.summary_freq, next_checkpoint=pc.checkpoint_interval)

    if ckpt is not None:
        spec = ckpt.get("spec", {})
        if spec.get("obs_dim") != obs_dim:
            raise UserError(f"checkpoint {ckpt_path} was trained on observations of size {spec.get('obs_dim')}, "
                            f"but mode {cfg.mode!r} with this config gives {obs_dim}; resume with the run's "
                            "own mode and ISM settings")
        if not same_network(spec, net.spec()):
            raise UserError(f"checkpoint {ckpt_path} holds a network {spec} that does not match the "
                            f"config's {net.spec()}")
        try:
            restore(ckpt, net, optimizer, value_norm, with_rng=True)
            counters = Counters(**ckpt["counters"])
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise UserError(f"checkpoint {ckpt_path} is corrupt ({type(exc).__name__}: {exc})") from None
    if config_to_write is not None:
        run.write_config(config_to_write)
    if ckpt is not None:
        run.truncate_metrics(counters.steps)
        run.log(f"resumed from {ckpt_path.name} at {counters.steps} steps")

    collector = Collector(env, net, value_norm, pc.gamma, dev)
    buf = Rollout.allocate(horizon, n_envs * n_robots, obs_dim, len(nvec), dev)
    window = EpisodeLog()
    window_updates: list[UpdateStats] = []
    window_start = (counters.steps, time.perf_counter())
    last_avg = [float("nan"), float("nan")]  # final and best average reward seen
    for row in run.read_metrics():
        r = row.get("avg_reward", float("nan"))
        if math.isfinite(r):
            last_avg = [r, r if not math.isfinite(last_avg[1]) else max(last_avg[1], r)]

    meta = {"mode": cfg.mode, "layout": cfg.layout, "n_robots": n_robots, "obs_dim": obs_dim,
            "seed": cfg.seed, "config_name": cfg.name}
    run.open_tensorboard(purge_step=counters.steps + 1 if resume else None)
    bar = tqdm(total=pc.max_steps, initial=min(counters.steps, pc.max_steps), unit="step", unit_scale=True,
               dynamic_ncols=True, disable=not progress, desc=run.name)

    def write_window(lr: float, clip: float, beta: float) -> None:
        ep = window.take()
        now = time.perf_counter()
        done_steps = counters.steps - window_start[0]
        row = {"steps": counters.steps, "wall_time": round(counters.wall_time, 3),
               "avg_reward": ep["reward"], "episode_length": ep["length"],
               "packages": ep["packages"], "trash_cleaned": ep["trash_cleaned"],
               "robots_shot": ep["robots_shot"], "trash_touched": ep["trash_touched"],
               "episodes": ep["episodes"], "step_reward": ep["step_reward"],
               "learning_rate": lr, "beta": beta, "epsilon": clip,
               "skipped_updates": counters.skipped_updates,
               "steps_per_s": done_steps / max(now - window_start[1], 1e-9)}
        for k in ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction"):
            row[k] = float(np.mean([getattr(u, k) for u in window_updates])) if window_updates else float("nan")
        run.append_metrics(row)
        window_updates.clear()
        if math.isfinite(row["avg_reward"]):
            best = row["avg_reward"] if not math.isfinite(last_avg[1]) else max(last_avg[1], row["avg_reward"])
            last_avg[:] = [row["avg_reward"], best]
            bar.set_postfix(avg_reward=f"{row['avg_reward']:.1f}", refresh=False)
        window_start_reset(now)

    def window_start_reset(now: float) -> None:
        nonlocal window_start
        window_start = (counters.steps, now)

    def summary(status: str) -> dict:
        out = {"status": status, "name": run.name, "steps": counters.steps, "updates": counters.updates,
               "skipped_updates": counters.skipped_updates, "wall_time": round(counters.wall_time, 3),
               "steps_per_s": counters.steps / counters.wall_time if counters.wall_time > 0 else None,
               "final_avg_reward": last_avg[0], "best_avg_reward": last_avg[1], "device": str(dev),
               "n_envs": n_envs, "batch_steps": batch_steps, "torch_threads": torch.get_num_threads(),
               "session": {k: round(v, 3) for k, v in timing.items()}, **meta}
        ckpts = run.checkpoints()
        out["checkpoint"] = ckpts[-1].name if ckpts else None
        run.write_summary(out)
        return out

    def save_checkpoint(state: dict) -> None:
        run.save_checkpoint({**state, **meta}, keep=pc.keep_checkpoints)

    boundary = snapshot(net, optimizer, value_norm, counters)  # last completed update
    status = "completed"
    lr = clip = beta = float("nan")
    timing = {"collect_s": 0.0, "update_s": 0.0}
    t_last = t_begin = time.perf_counter()
    summary("running")
    ctrl_c = CtrlC().install()  # a Ctrl+C is raised at the checks below, never lost
    try:
        while counters.steps < pc.max_steps and (stop_at is None or counters.steps < stop_at) \
                and (time_limit is None or time.perf_counter() - t_begin < time_limit):
            ctrl_c.check()
            # 1. anneal: ML-Agents decays from the step count at the start of the update
            lr = decayed(pc.learning_rate_schedule, pc.learning_rate, pc.learning_rate_min, counters.steps, pc.max_steps)
            clip = decayed(pc.epsilon_schedule, pc.epsilon, pc.epsilon_min, counters.steps, pc.max_steps)
            beta = decayed(pc.beta_schedule, pc.beta, pc.beta_min, counters.steps, pc.max_steps)
            for group in optimizer.param_groups:
                group["lr"] = lr

            # 2. collect n_envs * n_robots * horizon agent steps with the current policy
            collector.log = EpisodeLog()
            t0 = time.perf_counter()
            collector.collect(buf)
            ctrl_c.check()
            t1 = time.perf_counter()

            # 3-4. GAE and the clipped-objective epochs (skipped on NaN/Inf)
            stats = ppo_update(net, optimizer, collector.dist, value_norm, buf, pc, clip, beta) if buf.finite else None
            if stats is None:
                restore(boundary, net, optimizer, value_norm, with_rng=False)
                counters.skipped_updates += 1
                why = "observation or reward" if not buf.finite else "loss or gradient"
                msg = f"skipped update at {counters.steps} steps: NaN/Inf in {why}"
                run.log(msg)
                bar.write(f"warning: {msg}")
            else:
                window_updates.append(stats)
                counters.updates += 1

            now = time.perf_counter()
            timing["collect_s"] += t1 - t0
            timing["update_s"] += now - t1
            counters.wall_time += now - t_last
            t_last = now
            counters.steps += batch_steps
            window.merge(collector.log)  # only now: an interrupted rollout never reaches the metrics
            bar.update(batch_steps)

            # 5. bookkeeping at update boundaries
            if counters.steps >= counters.next_summary:
                write_window(lr, clip, beta)
                counters.next_summary = (counters.steps // pc.summary_freq + 1) * pc.summary_freq
            due = counters.steps >= counters.next_checkpoint
            if due:
                counters.next_checkpoint = (counters.steps // pc.checkpoint_interval + 1) * pc.checkpoint_interval
            boundary = snapshot(net, optimizer, value_norm, counters)
            if due:
                save_checkpoint(boundary)
        if counters.steps < pc.max_steps:
            status = "stopped"
    except KeyboardInterrupt:
        status = "interrupted"
        # Put everything back to the last completed update (an update may have been cut
        # in half) and save that: exactly a periodic checkpoint taken at that step.
        restore(boundary, net, optimizer, value_norm, with_rng=True)
        counters = Counters(**boundary["counters"])
        run.log(f"interrupted; saving a checkpoint at {counters.steps} steps")
        bar.write(f"interrupted: saving a checkpoint at {counters.steps} steps in {run.path}")
    except BaseException as exc:
        # anything else (a bug, a bad live edit, out of memory): say so in the run folder;
        # the last periodic checkpoint stays the resume point
        run.log(f"failed at {counters.steps} steps: {type(exc).__name__}: {exc}")
        summary("failed")
        run.close()
        raise
    finally:
        ctrl_c.uninstall()
        bar.close()

    if counters.steps > window_start[0] or window_updates:
        write_window(lr, clip, beta)  # the partial window, so the metrics so far are kept
    save_checkpoint(boundary)
    if status == "completed":
        run.save_policy(policy_record(boundary, meta))
    result = summary(status)
    run.close()
    if status == "interrupted":
        raise KeyboardInterrupt
    return result
