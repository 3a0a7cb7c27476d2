"""Peer simulators, measured by `ism-lab bench env --peer NAME` in the same run as ours
and the same way: one batch of worlds per process (`--procs` of them, one core each),
random actions drawn before the clock starts, agent steps per second summed over the
processes. So a user can hold the simulator against the field on their own machine.

vmas: VMAS's `discovery` scenario (Bettini et al., "VMAS: A Vectorized Multi-Agent
Simulator for Collective Robot Learning"), the nearest peer: a team of 2D robots on a
batched torch physics looking for targets. `--robots` agents (4), 25 targets (as our 25
packages), discrete actions, one torch thread per process. Needs the optional extra:
pip install -e ".[peers]" (torch is not pulled: VMAS takes the one installed).
"""

from __future__ import annotations

import importlib.metadata
import importlib.util

from ism_lab.bench.timing import time_steps
from ism_lab.errors import UserError

PEERS = ("vmas",)
INSTALL = 'pip install -e ".[peers]" (or bash scripts/setup.sh --peers)'
VMAS_TARGETS = 25


def require(peer: str) -> str:
    """The peer's version, or one clear message naming the install command."""
    try:
        found = importlib.util.find_spec(peer) is not None
    except (ImportError, ValueError):  # a broken install, or one blocked in sys.modules
        found = False
    if not found:
        raise UserError(f"--peer {peer} needs {peer.upper()}, an optional extra: {INSTALL}")
    return importlib.metadata.version(peer)


def vmas_worker(job: tuple) -> dict:
    """One process's batch of VMAS discovery worlds for `seconds` (an argument tuple, so
    a process pool can map it)."""
    n_envs, n_agents, seconds, seed = job
    import warnings

    warnings.filterwarnings("ignore", module="gym")  # gym's notice that it is unmaintained
    try:
        import torch
        import vmas
    except ModuleNotFoundError as exc:  # vmas there, one of its own requirements not
        raise UserError(f"--peer vmas: {exc}; {INSTALL}") from None

    torch.set_num_threads(1)
    env = vmas.make_env(
        scenario="discovery",
        num_envs=n_envs,
        device="cpu",
        continuous_actions=False,
        n_agents=n_agents,
        n_targets=VMAS_TARGETS,
        seed=seed,
    )
    env.reset()
    actions = [[env.get_random_action(agent) for agent in env.agents] for _ in range(64)]
    return time_steps(env.step, actions, seconds, n_envs * n_agents)


WORKERS = {"vmas": vmas_worker}
SCENARIO = {"vmas": "discovery"}
