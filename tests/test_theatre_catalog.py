"""The theatre's catalog: every policy of a run folder, a sweep output folder or a folder
of runs, described from their small files; bad paths refused with one message; a run
that cannot play flagged; and "train from here" copies a run elsewhere and continues the
copy. Nothing is ever written into a watched folder."""

import json
import re
import shutil

import pytest
import yaml

from ism_lab.config import ExperimentConfig, validate_section
from ism_lab.errors import UserError
from ism_lab.rl.runs import RunDir
from ism_lab.rl.trainer import Trainer
from ism_lab.theatre.catalog import (
    copy_run_for_training,
    ensure_outside,
    filter_entries,
    find,
    scan,
    scan_path,
    sort_entries,
)
from ism_lab.theatre.players import load_player
from theatre_fixtures import copy_tree, fingerprint


def by_name(entries):
    return {e.name: e for e in entries}


def test_a_sweep_lists_its_trials_and_baselines_with_their_numbers(theatre_sweep):
    before = fingerprint(theatre_sweep)
    entries = scan([theatre_sweep])
    names = by_name(entries)
    assert list(names) == [
        "open_local_seed0",
        "open_shared_seed0",
        "random (open_seed0)",
        "greedy (open_seed0)",
        "random",
        "greedy",
    ]
    shared = names["open_shared_seed0"]
    run = theatre_sweep / "runs" / "open_shared_seed0"
    summary = json.loads((run / "summary.json").read_text())
    record = json.loads((run / "eval.json").read_text())
    config = yaml.safe_load((run / "config.yaml").read_text())
    assert (shared.kind, shared.layout, shared.mode, shared.seed, shared.n_robots) == (
        "trained",
        "open",
        "shared",
        0,
        4,
    )
    assert shared.encoder == config["ppo"]["encoder"] and shared.network == "2x128"
    assert shared.comm == config["comm"] and shared.occlusion is False
    assert shared.steps == summary["steps"] == 1024 and shared.final_avg_reward == summary["final_avg_reward"]
    (row,) = [r for r in record["rows"] if r["n_robots"] == 4 and r["actions"] == "sampled"]  # the report's actions
    assert shared.eval_score == row["episode_reward"] and "4 robots, sampled" in shared.eval_note
    assert shared.sweep == "paper_quick" and shared.playable and shared.source == theatre_sweep
    assert names["open_local_seed0"].comm == {}  # no radio in local mode
    greedy = names["greedy (open_seed0)"]
    base = json.loads((theatre_sweep / "baselines" / "open_seed0" / "eval.json").read_text())
    (g,) = [r for r in base["rows"] if r["policy"] == "greedy" and r["n_robots"] == 4]
    assert (greedy.kind, greedy.layout, greedy.mode, greedy.seed) == ("scripted", "open", None, 0)
    assert greedy.eval_score == g["episode_reward"]
    assert names["greedy"].path is None and names["greedy"].layout is None  # the built-in: any world
    # stable keys, one per policy; the Runs tab's rows are plain values
    assert [e.key for e in scan([theatre_sweep])] == [e.key for e in entries]
    assert len({e.key for e in entries}) == len(entries)
    assert json.loads(json.dumps(shared.row()))["path"] == str(run)
    assert fingerprint(theatre_sweep) == before  # only read


def test_a_run_folder_and_a_folder_of_runs(theatre_run, theatre_sweep):
    (entry,) = scan_path(theatre_run)
    assert (entry.name, entry.mode, entry.n_robots, entry.seed, entry.eval_score) == (
        "global_run",
        "global",
        3,
        3,
        None,
    )
    assert entry.final_avg_reward == json.loads((theatre_run / "summary.json").read_text())["final_avg_reward"]
    folder_of_runs = scan_path(theatre_sweep / "runs")
    assert [e.name for e in folder_of_runs] == ["open_local_seed0", "open_shared_seed0"]
    # a run watched twice (as itself and inside its sweep) is listed once
    both = scan([theatre_sweep, theatre_sweep / "runs" / "open_local_seed0", theatre_run], builtins=False)
    assert [e.name for e in both] == [
        "open_local_seed0",
        "open_shared_seed0",
        "random (open_seed0)",
        "greedy (open_seed0)",
        "global_run",
    ]


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda tmp: tmp / "nowhere", "no such folder"),
        (lambda tmp: (tmp / "notes.txt", (tmp / "notes.txt").write_text("hi"))[0], "is a file, not a run folder"),
        (
            lambda tmp: (tmp / "empty", (tmp / "empty").mkdir())[0],
            "is neither a run folder (no config.yaml) nor a sweep",
        ),
    ],
)
def test_a_path_that_is_neither_is_refused_with_one_message(tmp_path, make, needle, theatre_run):
    path = make(tmp_path)
    with pytest.raises(UserError, match="^" + re.escape(str(path))) as err:
        scan([theatre_run, path])  # one bad path refuses the whole list
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_runs_that_cannot_play_are_listed_and_refused(tmp_path, theatre_sweep):
    folder = tmp_path / "runs"
    src = theatre_sweep / "runs" / "open_local_seed0"
    unfinished = copy_tree(src, folder / "unfinished")
    (unfinished / "policy.pt").unlink()
    shutil.rmtree(unfinished / "checkpoints")
    broken = copy_tree(src, folder / "broken")
    (broken / "config.yaml").write_text("world: {n_robots: many}\n")
    entries = by_name(scan_path(folder))
    assert entries["unfinished"].problem == "no policy.pt and no checkpoint yet"
    assert entries["broken"].problem.startswith("config.yaml does not validate (world.n_robots")
    assert not entries["unfinished"].playable and filter_entries(entries.values(), playable=True) == []
    for name in ("unfinished", "broken"):
        with pytest.raises(UserError, match=f"{name} cannot be played: "):
            load_player(entries[name])
        with pytest.raises(UserError, match=f"{name} cannot be continued"):
            copy_run_for_training(entries[name], tmp_path / "dashboard")


def test_the_catalog_reads_no_torch_file(tmp_path, theatre_sweep):
    # 45 runs whose policies are not even torch files: listed (and fast), because
    # listing reads only config.yaml, summary.json and eval.json
    src = theatre_sweep / "runs" / "open_shared_seed0"
    for k in range(45):
        run = tmp_path / "many" / f"run{k:02d}"
        run.mkdir(parents=True)
        for name in ("config.yaml", "summary.json", "eval.json"):
            shutil.copy(src / name, run / name)
        (run / "policy.pt").write_bytes(b"not a torch file")
    entries = scan_path(tmp_path / "many")
    assert len(entries) == 45 and all(e.playable for e in entries)
    with pytest.raises(UserError, match="is corrupt or not an ism-lab file"):
        load_player(entries[0])  # reading it is the player's business


def test_sorting_and_filtering(theatre_sweep, theatre_run):
    entries = scan([theatre_sweep, theatre_run])
    ranked = sort_entries(entries, "final_avg_reward", descending=True)
    rewards = [e.final_avg_reward for e in ranked]
    known = [r for r in rewards if r is not None]
    assert known == sorted(known, reverse=True) and rewards[len(known) :] == [None] * (len(rewards) - len(known))
    assert [e.name for e in sort_entries(entries, "mode")][:3] == [
        "global_run",
        "open_local_seed0",
        "open_shared_seed0",
    ]
    shared = filter_entries(entries, mode="shared")
    assert {e.name for e in shared} == {
        "open_shared_seed0",
        "random (open_seed0)",
        "greedy (open_seed0)",
        "random",
        "greedy",
    }  # scripted policies play in any mode
    assert {e.name for e in filter_entries(entries, layout="office")} == {"random", "greedy"}
    assert {e.name for e in filter_entries(entries, kind="trained", layout="open")} == {
        "open_local_seed0",
        "open_shared_seed0",
        "global_run",
    }
    assert find(entries, "scripted:greedy").name == "greedy"
    with pytest.raises(UserError, match="cannot sort by 'colour'"):
        sort_entries(entries, "colour")
    with pytest.raises(UserError, match="no policy 'run:/gone'"):
        find(entries, "run:/gone")


def test_train_from_here_copies_the_run_and_continues_the_copy(tmp_path, theatre_sweep):
    before = fingerprint(theatre_sweep)
    entry = by_name(scan([theatre_sweep]))["open_shared_seed0"]
    with pytest.raises(UserError, match="lies inside the watched folder"):
        copy_run_for_training(entry, theatre_sweep / "runs")  # nothing is written into a watched folder
    with pytest.raises(UserError, match="scripted policy: there is nothing to train"):
        copy_run_for_training(by_name(scan([theatre_sweep]))["greedy"], tmp_path)
    root = tmp_path / "dashboard"
    run = copy_run_for_training(entry, root)
    again = copy_run_for_training(entry, root)
    assert (run.name, again.name) == ("open_shared_seed0_continued", "open_shared_seed0_continued-2")
    assert sorted(p.name for p in root.iterdir()) == [run.name, again.name]  # no partial folder left
    src = theatre_sweep / "runs" / "open_shared_seed0"
    newest = sorted((src / "checkpoints").glob("ckpt_*.pt"))[-1]
    assert [p.name for p in run.checkpoints()] == [newest.name]
    assert (
        not (run.path / "eval.json").exists()
        and (run.path / "metrics.csv").read_text() == (src / "metrics.csv").read_text()
    )
    assert "copied from" in (run.path / "train.log").read_text()
    # the trainer goes on from the copy's checkpoint, for longer than the run was asked to train
    cfg = validate_section(ExperimentConfig, run.read_config(), "copy")
    # (saving at every update and keeping one: the rotation deletes the checkpoint it started from)
    cfg = cfg.model_copy(
        update={
            "ppo": cfg.ppo.model_copy(update={"max_steps": 2048, "checkpoint_interval": 256, "keep_checkpoints": 1})
        }
    )
    trainer = Trainer(cfg, run, checkpoint=run.load_last_checkpoint(), config_to_write=cfg.model_dump(mode="json"))
    assert trainer.counters.steps == 1024
    trainer.update()
    summary = trainer.close("stopped")
    assert summary["steps"] == 1536 and summary["name"] == run.name
    assert RunDir(run.name, root).read_summary()["steps"] == 1536
    # ...but the copy keeps where it started, outside the rotation
    assert newest.name not in [p.name for p in run.checkpoints()]
    kept = run.path / "checkpoints" / f"started_from_{newest.name}"
    assert kept.read_bytes() == newest.read_bytes()
    assert fingerprint(theatre_sweep) == before


def test_ensure_outside(tmp_path):
    watched = tmp_path / "watched"
    watched.mkdir()
    assert ensure_outside(tmp_path / "elsewhere" / "x.npz", [watched]) == (tmp_path / "elsewhere" / "x.npz").resolve()
    for inside in (watched, watched / "a" / "b.mp4", watched / ".." / "watched" / "c"):
        with pytest.raises(UserError, match="nothing is written into a watched folder"):
            ensure_outside(inside, [None, watched])
