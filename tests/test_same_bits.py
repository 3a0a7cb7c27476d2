"""Issue 27, point 2: making training faster changed none of its numbers. Each run of
`tests/bit_exact_runs.py` (five methods and both encoders, short, with episode ends) must
give the metrics.csv and the final weights that main gave at 91c82b4, before the speed
work, bit for bit. The references hold for the CPU kernels they were made with (torch's
version and CPU capability); elsewhere the test says so and skips."""

import json
import math
from pathlib import Path

import pytest

from tests.bit_exact_runs import RUNS, environment, run

REFERENCE = json.loads((Path(__file__).parent / "data" / "same_bits.json").read_text())


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.mark.parametrize("name", list(RUNS))
def test_metrics_and_weights_are_those_of_main_before_the_speed_work(name):
    if environment() != REFERENCE["environment"]:
        pytest.skip(f"the references were made with {REFERENCE['environment']}, this is {environment()}")
    want, got = REFERENCE["runs"][name], run(name)
    assert len(got["metrics"]) == len(want["metrics"]) == 3
    for i, (g, w) in enumerate(zip(got["metrics"], want["metrics"])):
        assert set(w) <= set(g)  # columns main had; the speed work added policy_lag (0 in sync)
        assert set(g) - set(w) == {"policy_lag"} and float(g["policy_lag"]) == 0.0
        diff = {k: (g[k], w[k]) for k in w if not same(g[k], w[k])}
        assert not diff, f"{name}, metrics row {i}: (now, before) {diff}"
    assert got["weights_sha256"] == want["weights_sha256"], f"{name}: the final weights differ"
