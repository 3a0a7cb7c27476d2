"""`ism-lab bench train --json`: the end-to-end training throughput line (the figure
itself is measured, never asserted)."""

import json

from ism_lab.cli import main


def test_bench_train_json(capsys):
    argv = ["bench", "train", "--json", "--seconds", "0.5", "--mode", "local", "--robots", "2",
            "--set", "ppo.n_envs=4", "--set", "ppo.time_horizon=32", "--set", "ppo.batch_size=128"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["mode"] == "local" and out["n_robots"] == 2
    assert out["agent_steps_per_s"] > 0 and out["steps"] >= 256 and out["steps"] % 256 == 0
