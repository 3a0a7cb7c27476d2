"""`ism-lab eval`: the trained policy next to random and greedy, per team size."""

import json

import pytest

from ism_lab.cli import main
from ism_lab.config import load_experiment
from ism_lab.rl.evaluate import evaluate_policies, rollout_totals, scripted_policy
from ism_lab.rl.ppo import train
from ism_lab.rl.runs import RunDir

TINY = {
    "world.n_robots": 2,
    "mode": "shared",
    "world.episode_length": 100,
    "ppo.n_envs": 4,
    "ppo.time_horizon": 32,
    "ppo.batch_size": 128,
    "ppo.summary_freq": 512,
    "ppo.max_steps": 512,
}


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("evalruns")
    cfg = load_experiment(None, overrides=TINY)
    run = RunDir("ev", root=root / "runs")
    run.create(cfg.model_dump(mode="json"))
    train(cfg, run, progress=False)
    return root


def test_eval_json_lines(trained_run, capsys, monkeypatch):
    monkeypatch.chdir(trained_run)
    assert main(["eval", "--run", "runs/ev", "--robots", "2", "3", "--steps", "120", "--envs", "4", "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(r["policy"], r["actions"], r["n_robots"]) for r in rows] == [
        (p, a, n)
        for n in (2, 3)
        for p, a in (
            ("trained", "deterministic"),
            ("trained", "sampled"),
            ("random", "scripted"),
            ("greedy", "scripted"),
        )
    ]
    for r in rows:
        assert {"policy", "n_robots", "packages", "trash", "team_score", "score_per_robot"} <= r.keys()
        assert r["steps"] == 120 and r["mode"] == "shared" and r["layout"] == "open"
        assert r["score_per_robot"] == pytest.approx(r["team_score"] / r["n_robots"], abs=1e-3)
        # Eq. 1 from the counts
        assert r["team_score"] == pytest.approx(
            2 * r["packages"] + 0.2 * r["trash"] - 2 * r["robots_shot"] - 2 * r["trash_touched"], abs=1e-3
        )


def test_eval_table_and_other_layout(trained_run, capsys, monkeypatch):
    monkeypatch.chdir(trained_run)
    assert main(["eval", "--run", "ev", "--robots", "4", "--steps", "40", "--layout", "office"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split()[:3] == ["policy", "actions", "robots"]
    assert len(out.splitlines()) == 2 + 4


def test_evaluation_is_seeded_and_the_baselines_differ():
    cfg = load_experiment(None, overrides={"world.episode_length": 100})
    a = rollout_totals(
        scripted_policy("random", cfg, 0), cfg, layout="open", mode="shared", n_robots=3, steps=200, seed=5, n_envs=4
    )
    b = rollout_totals(
        scripted_policy("random", cfg, 0), cfg, layout="open", mode="shared", n_robots=3, steps=200, seed=5, n_envs=4
    )
    assert a == b
    rows = list(evaluate_policies(cfg, None, robots=[3], steps=400, seed=5, n_envs=4))
    assert [r["policy"] for r in rows] == ["random", "greedy"]
    greedy, random = rows[1], rows[0]
    assert greedy["packages"] > random["packages"]
