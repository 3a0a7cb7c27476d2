"""Which pipeline `ism-lab reproduce` gives a sweep's trials when the sweep does not say:
the faster on this machine (ism_lab/sweep/pipeline_choice.py), and never a mix."""

import pytest

from ism_lab.cli import main
from ism_lab.sweep.pipeline_choice import choose_pipeline, read_measurement, write_measurement

QUICK_PLAN = ["reproduce", "--quick", "--plan"]  # 2 layouts x 3 modes x 2 seeds = 12 trials


@pytest.fixture(autouse=True)
def own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ISM_LAB_CACHE_DIR", str(tmp_path / "cache"))


def measured(faster: str) -> None:
    write_measurement(
        {
            "sync_pair_steps_per_s": 20000.0,
            "async_one_steps_per_s": 14000.0 if faster == "sync" else 26000.0,
            "faster": faster,
        }
    )


def test_the_rules_in_order():
    # what the sweep says rules; a cluster and a single CPU are sync
    assert choose_pipeline(explicit="async", cpus=1, address=None, trials_to_train=50)[0] == "async"
    assert choose_pipeline(explicit=None, cpus=None, address="10.0.0.5:6379", trials_to_train=1)[0] == "sync"
    assert choose_pipeline(explicit=None, cpus=1, address=None, trials_to_train=1)[0] == "sync"
    # unmeasured: async only where sync would leave pairs of cores idle
    assert choose_pipeline(explicit=None, cpus=2, address=None, trials_to_train=1)[0] == "async"
    assert choose_pipeline(explicit=None, cpus=2, address=None, trials_to_train=2)[0] == "sync"
    assert choose_pipeline(explicit=None, cpus=8, address=None, trials_to_train=4)[0] == "async"
    # a measurement of this machine decides, whatever the count
    measured("async")
    assert read_measurement()["faster"] == "async"
    assert choose_pipeline(explicit=None, cpus=2, address=None, trials_to_train=50)[0] == "async"
    measured("sync")
    choice, why = choose_pipeline(explicit=None, cpus=2, address=None, trials_to_train=1)
    assert choice == "sync" and "bench pipeline" in why and "20,000" in why


def test_a_broken_cache_is_no_measurement(tmp_path):
    (tmp_path / "cache").mkdir()
    (tmp_path / "cache" / "pipeline_bench.json").write_text("{not json")
    assert read_measurement() is None
    measured("async")  # and writing replaces it
    assert read_measurement()["faster"] == "async"


def test_reproduce_applies_the_choice_and_cpus_rules(tmp_path, capsys):
    out = ["--out", str(tmp_path / "sweep")]
    assert main([*QUICK_PLAN, *out, "--cpus", "2"]) == 0
    assert "pipeline sync: 12 trials on 2 CPUs" in capsys.readouterr().out
    assert main([*QUICK_PLAN, *out, "--cpus", "2", "--seeds", "1", "--layouts", "open", "--modes", "shared"]) == 0
    assert "pipeline async: 1 trial(s) to train on 2 CPUs" in capsys.readouterr().out
    measured("async")
    assert main([*QUICK_PLAN, *out, "--cpus", "1"]) == 0  # --cpus still rules
    assert "pipeline sync: 1 CPU" in capsys.readouterr().out
    assert main([*QUICK_PLAN, *out, "--cpus", "2"]) == 0
    assert "pipeline async: the faster on this machine" in capsys.readouterr().out
    assert main([*QUICK_PLAN, *out, "--set", "ppo.pipeline=sync"]) == 0
    assert "pipeline sync: as the sweep says" in capsys.readouterr().out


def test_a_sweep_goes_on_with_the_pipeline_it_began_with(tmp_path, capsys):
    from ism_lab.rl.runs import RunDir
    from ism_lab.sweep.config import load_sweep
    from ism_lab.sweep.plan import tasks_of

    out = tmp_path / "sweep"
    sweep = load_sweep(quick=True)
    first = next(t for t in tasks_of(sweep, out) if t.kind == "trial")
    cfg = first.config.model_copy(update={"ppo": first.config.ppo.model_copy(update={"pipeline": "async"})})
    RunDir(first.folder.name, first.folder.parent).create(cfg.model_dump(mode="json"))
    assert main([*QUICK_PLAN, "--out", str(out), "--cpus", "2"]) == 0  # unmeasured, 12 trials: sync otherwise
    assert "pipeline async: as the sweep says" in capsys.readouterr().out
