"""What a sweep publishes (REPORT.md, results.json, sweep.json) names files relative to
the repository or to the output folder, never by where this machine keeps them; and its
wall time says which invocations it could not count."""

import json
import shutil
import warnings
from pathlib import Path

import pytest

from ism_lab.config import REPO_ROOT
from ism_lab.report.write import write_report
from ism_lab.sweep.config import load_sweep
from ism_lab.sweep.driver import record_invocation, update_invocation

QUICK = REPO_ROOT / "static_configs" / "experiments" / "paper_quick.yaml"


def published(out: Path) -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # figures of a sweep with no finished trial yet: empty legends
        report = write_report(out).read_text()
    return report + (out / "results.json").read_text() + (out / "sweep.json").read_text()


def config_line(out: Path) -> str:
    return next(line for line in (out / "REPORT.md").read_text().splitlines() if "Sweep config" in line)


@pytest.mark.parametrize("where", ["repository", "output folder", "elsewhere"])
def test_the_sweep_config_is_named_without_machine_paths(where, tmp_path, monkeypatch):
    out = tmp_path / "runs" / "out"
    config = {
        "repository": QUICK,
        "output folder": out / "my_sweep.yaml",
        "elsewhere": tmp_path / "scratch" / "my_sweep.yaml",
    }[where]
    if where != "repository":
        config.parent.mkdir(parents=True, exist_ok=True)
        # the copy names its base experiment by an absolute path, as a user's own file may
        config.write_text(
            QUICK.read_text().replace(
                "experiment: default.yaml", f"experiment: {REPO_ROOT / 'static_configs/experiments/default.yaml'}"
            )
        )
    monkeypatch.chdir(tmp_path)  # a driver started outside the repository
    sweep = load_sweep(config, layouts=["open"], modes=["local"], seeds=1)
    record_invocation(out, sweep, {"argv": ["ism-lab", "reproduce"], "planned": {"fresh": 2}})
    text = published(out)
    assert str(REPO_ROOT) not in text and str(tmp_path) not in text
    shown = {
        "repository": "static_configs/experiments/paper_quick.yaml",
        "output folder": "my_sweep.yaml",
        "elsewhere": "my_sweep.yaml",
    }[where]
    assert f"Sweep config: `{shown}`" in config_line(out)
    assert "base experiment `static_configs/experiments/default.yaml`" in config_line(out)


def test_an_older_sweep_json_with_absolute_paths_is_reported_relative(tmp_path):
    """A sweep.json written before this fix (absolute paths of the machine that ran it)
    still gives a report without them (`--report-only` rebuilds it)."""
    out = tmp_path / "out"
    sweep = load_sweep(quick=True, layouts=["open"], modes=["local"], seeds=1)
    record_invocation(out, sweep, {"argv": ["ism-lab", "reproduce"], "planned": {"fresh": 2}})
    data = json.loads((out / "sweep.json").read_text())
    data["config_file"] = str(QUICK)
    data["experiment_file"] = str(REPO_ROOT / "static_configs" / "experiments" / "default.yaml")
    (out / "sweep.json").write_text(json.dumps(data))
    write_report(out)
    line = config_line(out)
    assert str(REPO_ROOT) not in line
    assert (
        "`static_configs/experiments/paper_quick.yaml`" in line and "`static_configs/experiments/default.yaml`" in line
    )
    shutil.rmtree(out)


def test_the_wall_time_counts_killed_invocations_to_their_last_heartbeat(tmp_path):
    """An invocation killed outright (SIGKILL, a machine gone) never records its wall
    time: the report counts it to its last heartbeat, and says how many it could not
    count at all, instead of giving the others' sum as the sweep's."""
    out = tmp_path / "out"
    sweep = load_sweep(quick=True, layouts=["open"], modes=["local"], seeds=1)
    for wall_s, alive_s in ((600.0, 540.0), (None, None), (None, 120.0), (60.0, None)):
        index = record_invocation(out, sweep, {"argv": ["ism-lab", "reproduce"], "planned": {"fresh": 2}})
        if alive_s is not None:
            update_invocation(out, index, alive_s=alive_s)
        if wall_s is not None:
            update_invocation(out, index, wall_s=wall_s, failed=[])
    published(out)
    line = next(line for line in (out / "REPORT.md").read_text().splitlines() if "Wall time" in line)
    assert line.startswith(
        "- Wall time: 13m00s over 4 invocation(s) (1 killed before the end: counted to the "
        "last heartbeat, at most a minute short each; 1 killed before any heartbeat: not "
        "counted); "
    ), line
