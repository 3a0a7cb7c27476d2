"""The one way the simulator benchmarks time a batch of worlds (ours and the peers'):
a few warm-up steps, then pre-drawn actions in a loop for `seconds`."""

from __future__ import annotations

import resource
import time


def time_steps(step, actions, seconds: float, decisions_per_step: int) -> dict:
    """Call `step(actions[i % len(actions)])` for `seconds` after 5 warm-up calls; agent
    decisions made, elapsed time and the process's peak memory. The actions are drawn
    before the clock starts: the benchmark measures the simulator, not the generator."""
    for i in range(5):
        step(actions[i % len(actions)])
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step(actions[steps % len(actions)])
        steps += 1
    return {
        "decisions": steps * decisions_per_step,
        "elapsed": time.perf_counter() - start,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
