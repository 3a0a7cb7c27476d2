"""`ism-lab bench train --json`: the end-to-end training throughput line (the figure
itself is measured, never asserted)."""

import json

from ism_lab.cli import main


def test_bench_train_json(capsys):
    argv = [
        "bench",
        "train",
        "--json",
        "--seconds",
        "0.5",
        "--mode",
        "local",
        "--robots",
        "2",
        "--set",
        "ppo.n_envs=4",
        "--set",
        "ppo.time_horizon=32",
        "--set",
        "ppo.batch_size=128",
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["mode"] == "local" and out["n_robots"] == 2
    assert out["agent_steps_per_s"] > 0 and out["steps"] >= 256 and out["steps"] % 256 == 0


SMALL = [
    "--mode",
    "local",
    "--robots",
    "2",
    "--set",
    "ppo.n_envs=4",
    "--set",
    "ppo.time_horizon=32",
    "--set",
    "ppo.batch_size=128",
]


def test_bench_train_prints_the_limit_of_the_config_beside_its_figure(capsys):
    assert main(["bench", "train", "--seconds", "0.5", *SMALL, "--set", "ppo.encoder=mlp"]) == 0
    text = capsys.readouterr().out
    assert "agent steps/s end to end" in text and "limit" in text and "on 1 core" in text


def test_the_multiply_adds_per_agent_step_are_the_layers_own():
    """mlp, local (508 inputs), 2 x 128, heads of 11 and 1: acting is one forward; the
    update 3 epochs of the forward and a backward of twice it, but the first layer's
    input (the observation) needs no gradient."""
    from ism_lab.bench.limit import macs_per_step
    from ism_lab.config import load_experiment

    cfg = load_experiment(None, overrides={"mode": "local", "ppo.encoder": "mlp"})
    layers = [508 * 128, 128 * 128, 128 * 11, 128 * 1]
    forward = sum(layers)
    backward = 2 * forward - layers[0]
    assert macs_per_step(cfg) == {
        "acting": forward,
        "update": 3 * (forward + backward),
        "total": forward + 3 * (forward + backward),
    }


def test_bench_profile_books_every_phase_of_real_training(capsys):
    """Every phase gets time, and they add up to the whole (nothing is left unbooked
    or booked twice beyond the timers' own jitter)."""
    from ism_lab.bench.profile import PHASES

    assert main(["bench", "profile", "--json", "--updates", "1", *SMALL]) == 0
    p = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    phases = p["us_per_agent_step"]
    assert set(phases) == set(PHASES) and all(phases[k] > 0 for k in PHASES)
    assert abs(sum(phases.values()) - p["us_per_agent_step_total"]) < 0.05 * p["us_per_agent_step_total"]
    assert p["macs_per_step"] == p["macs_acting"] + p["macs_update"] and p["limit_1_core"] > 0
    assert len(p["layers"]) == 3 + 2 + 2  # the grid's conv stack (local: no ISM), the trunk, the heads
