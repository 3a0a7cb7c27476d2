"""Evaluating policies (SPEC section 7, Table II): a trained run's policy next to the
random and greedy baselines, for several team sizes.

Steps here are team decision steps: every robot of the team decides `steps` times (the
simulated time is the same for every team size, so team scores compare fairly). They
are spread over `n_envs` parallel worlds. Counts are totals over the whole evaluation:
packages collected, trash cleaned, team score (the Eq. 1 reward summed over the team),
score per robot = team score / robots.

The functions are plain (config in, dicts out) so a sweep can call them directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from ism_lab.errors import UserError
from ism_lab.rl.fits import observation_misfit

if TYPE_CHECKING:
    from ism_lab.rl.networks import Policy

RESULT_KEYS = (
    "policy",
    "actions",
    "n_robots",
    "layout",
    "mode",
    "steps",
    "packages",
    "trash",
    "team_score",
    "score_per_robot",
    "robots_shot",
    "trash_touched",
    "coverage_packages",
    "coverage_trash",
    "episode_reward",
    "upload_bytes_per_robot_decision",
    "broadcast_bytes_per_robot_decision",
)


@dataclass
class TrainedPolicy:
    """A trained network as a batch policy: obs [E, N, D] (and, for a team network,
    links [E, N, N]: who hears whom this decision) -> actions [E, N, branches]. The policy
    alone runs (MAPPO's critic is not needed to act); sampled actions come from `generator`
    when given (the theatre's players: one each), else from torch's global one."""

    net: Policy
    deterministic: bool = True
    name: str = "trained"
    generator: torch.Generator | None = None

    def __post_init__(self):
        from ism_lab.rl.networks import MultiCategorical

        self.net.eval()
        self.dist = MultiCategorical(self.net.nvec)

    @torch.inference_mode()
    def __call__(self, obs: np.ndarray, links: np.ndarray | None = None) -> np.ndarray:
        E, N, D = obs.shape
        # a non-finite observation (a bug upstream) must not turn into NaN logits and actions
        x = torch.nan_to_num(torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32)).reshape(E * N, D))
        logits = self.net.logits(x, None if links is None else torch.from_numpy(np.ascontiguousarray(links)))
        return (
            self.dist.sample(logits, deterministic=self.deterministic, generator=self.generator)
            .reshape(E, N, -1)
            .numpy()
        )


def load_run(run_name: str, root=None):
    """(ExperimentConfig, network, policy record) of a run folder; clear errors only.
    With `root`, `run_name` is one folder name under it; without, any path the command
    line gave (`RunDir.from_cli`)."""
    from ism_lab.config import ExperimentConfig, validate_section
    from ism_lab.rl.runs import RunDir

    run = RunDir(run_name, root) if root is not None else RunDir.from_cli(run_name)
    if not run.path.is_dir():
        raise UserError(f"no run at {run.path}")
    cfg = validate_section(ExperimentConfig, run.read_config(), str(run.config_path))
    record = run.load_policy()
    return cfg, network_of(record, cfg.mode, run.path), record


def network_of(record: dict, mode: str, where) -> Policy:
    """The network a policy record (policy.pt or a checkpoint) holds, for `mode`; clear
    errors only, naming `where` the record came from."""
    from ism_lab.rl.networks import check_method, network_from_spec

    check_method(record.get("spec") or {}, mode, f"the policy of {where}")
    try:
        net = network_from_spec(record["spec"])
        net.load_state_dict(record["model"])
    except (KeyError, TypeError, RuntimeError) as exc:
        raise UserError(f"the policy in {where} is corrupt ({type(exc).__name__}: {str(exc)[:200]})") from None
    return net


def rollout_totals(
    policy, cfg, *, layout: str, mode: str, n_robots: int, steps: int, seed: int = 0, n_envs: int = 10
) -> dict:
    """Run `policy` for `steps` team decision steps and total what happened."""
    from ism_lab.env import BatchEnv

    n_envs = max(1, min(n_envs, steps))
    per_world = math.ceil(steps / n_envs)
    env = BatchEnv(
        cfg.world, cfg.ism, layout=layout, mode=mode, n_envs=n_envs, n_robots=n_robots, seed=seed, comm=cfg.comm
    )
    net = getattr(policy, "net", None)
    if net is not None:
        from ism_lab.rl.networks import check_method

        check_method(net.spec(), mode, "this network")
    if net is not None and observation_misfit(net.spec(), env.obs_dim) is not None:
        raise UserError(
            f"the policy expects observations of size {net.obs_dim} but mode {mode!r} gives "
            f"{env.obs_dim}; evaluate it in the mode it was trained in"
        )
    team = net is not None and net.team  # a CommNet acts for the team, with who hears whom
    obs = env.reset()
    tot = {"reward": 0.0, "packages": 0.0, "trash_cleaned": 0.0, "robots_shot": 0.0, "trash_touched": 0.0}
    seen = {"packages": [0, 0], "trash": [0, 0]}  # items the team observes, items on the floor
    # the radio: which robots talk (offline ones do not, where the method has a radio), and
    # how many items each talking robot observes (ISM-Shared's upload grows with them)
    online = ~env.offline_mask() if env.method.radio else np.ones(n_robots, dtype=bool)
    items_seen = 0
    for _ in range(per_world):
        obs, rew, _done, info = env.step(policy(obs, env.links) if team else policy(obs))
        tot["reward"] += float(np.sum(rew, dtype=np.float64))
        for k in ("packages", "trash_cleaned", "robots_shot", "trash_touched"):
            tot[k] += float(np.sum(info[k], dtype=np.float64))
        seen_now = env.seen
        assert seen_now is not None  # every step observes
        for kind, slots in (("packages", env.world.packages), ("trash", env.world.trash)):
            seen[kind][0] += int(seen_now[kind].any(axis=1).sum())
            seen[kind][1] += int(slots.active.sum())
            items_seen += int(seen_now[kind][:, online].sum())
    # Eq. 1 rewards are multiples of 0.2 summed in float32 by the env: round off the noise
    tot = {k: round(v, 4) for k, v in tot.items()}
    done_steps = per_world * n_envs
    from ism_lab.ism.bandwidth import radio_bytes

    talking = online.mean()
    radio = radio_bytes(mode, cfg.ism, cfg.ppo.message_size, items_seen / max(done_steps * online.sum(), 1))
    return {
        "n_robots": n_robots,
        "layout": str(layout),
        "mode": mode,
        "steps": done_steps,
        "packages": tot["packages"],
        "trash": tot["trash_cleaned"],
        "team_score": tot["reward"],
        "score_per_robot": round(tot["reward"] / n_robots, 4),
        "robots_shot": tot["robots_shot"],
        "trash_touched": tot["trash_touched"],
        # what ISM-Shared holds of what ISM-Global holds: the share of the items on the
        # floor that at least one robot observes, over the whole evaluation
        "coverage_packages": round(seen["packages"][0] / max(seen["packages"][1], 1), 4),
        "coverage_trash": round(seen["trash"][0] / max(seen["trash"][1], 1), 4),
        # per robot per episode: the unit of the training curve's average reward
        "episode_reward": round(tot["reward"] / n_robots * cfg.world.episode_length / done_steps, 4),
        # what the method puts on the radio (ism_lab/ism/bandwidth.py), mean over robots
        "upload_bytes_per_robot_decision": round(radio["upload"] * talking, 2),
        "broadcast_bytes_per_robot_decision": round(radio["broadcast"] * talking, 2),
    }


def scripted_policy(name: str, cfg, seed: int):
    from ism_lab.policies import make_scripted

    return make_scripted(name, seed=seed, cells=cfg.world.sensing.cells, cell=cfg.world.sensing.cell)


def evaluate_policies(
    cfg,
    net=None,
    *,
    robots=(3, 4, 5),
    steps: int = 50_000,
    layout: str | None = None,
    mode: str | None = None,
    seed: int = 0,
    n_envs: int = 10,
    baselines=("random", "greedy"),
    sampled: bool = True,
):
    """Yield one result dict per (policy, team size): the trained net (deterministic, and
    sampled if asked) and each baseline, all on the same seeded worlds."""
    layout = layout or cfg.layout
    mode = mode or cfg.mode
    for n in robots:
        runs = []
        if net is not None:
            runs.append(("trained", "deterministic", TrainedPolicy(net, deterministic=True)))
            if sampled:
                torch.manual_seed(seed)
                runs.append(("trained", "sampled", TrainedPolicy(net, deterministic=False)))
        for name in baselines:
            runs.append((name, "scripted", scripted_policy(name, cfg, seed)))
        for name, actions, policy in runs:
            res = rollout_totals(
                policy, cfg, layout=layout, mode=mode, n_robots=int(n), steps=steps, seed=seed, n_envs=n_envs
            )
            yield {"policy": name, "actions": actions, **res}


def evaluate_run(
    run_name: str,
    *,
    robots=(3, 4, 5),
    steps: int = 50_000,
    layout: str | None = None,
    seed: int = 0,
    n_envs: int = 10,
    baselines=("random", "greedy"),
    sampled: bool = True,
    root=None,
):
    """Evaluate a run folder's policy (its own mode; any layout and team size)."""
    cfg, net, _ = load_run(run_name, root)
    if layout is not None:
        from ism_lab.layouts import load_layout

        load_layout(layout, floor=cfg.world.floor)  # unknown layout: one clear message
    yield from evaluate_policies(
        cfg,
        net,
        robots=robots,
        steps=steps,
        layout=layout,
        seed=seed,
        n_envs=n_envs,
        baselines=baselines,
        sampled=sampled,
    )


def format_table(rows: list[dict]) -> str:
    head = (
        f"{'policy':<8} {'actions':<13} {'robots':>6} {'packages':>9} {'trash':>7} {'team score':>11} "
        f"{'per robot':>10} {'per episode':>12}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['policy']:<8} {r['actions']:<13} {r['n_robots']:>6} {r['packages']:>9.0f} "
            f"{r['trash']:>7.0f} {r['team_score']:>11.1f} {r['score_per_robot']:>10.1f} "
            f"{r['episode_reward']:>12.2f}"
        )
    return "\n".join(lines)
