"""Recordings: written and read back, frame i is the world after decision i (with the ISM
every robot received), a 1000-decision episode of 4 robots is well under 10 MB, edits of
the team or the items are recorded across, and a corrupt, foreign or other-version file
is refused with one message."""

import io
import json
import zipfile

import numpy as np
import pytest
import torch

from ism_lab.config import CommConfig, load_experiment
from ism_lab.env import BatchEnv
from ism_lab.errors import UserError
from ism_lab.theatre.arena import Arena
from ism_lab.theatre.catalog import scan
from ism_lab.theatre.players import load_player
from ism_lab.theatre.recording import VERSION, Recorder, load_recording, save_recording

SNAPSHOT_KEYS = ("robots", "headings", "frozen", "lasers", "laser_lengths", "packages", "trash")


def make_env(mode="shared", comm=None, n_robots=4, layout="open", seed=3, episode_length=60):
    cfg = load_experiment(None, overrides={"world.episode_length": episode_length})
    env = BatchEnv(
        cfg.world, cfg.ism, layout=layout, mode=mode, n_envs=1, n_robots=n_robots, seed=seed, comm=comm or CommConfig()
    )
    env.reset()
    return env


def play(env, recorder, decisions, rng):
    """Record the world as it is, then after every decision; returns what it looked like."""
    seen = []

    def keep(reward=None):
        recorder.add(env, 0, reward)
        snap = env.snapshot(0)
        snap["isms"] = (
            None
            if env.mode == "local"
            else (env.hub.received[0].copy() if env.hub is not None else env.ism(env.mode)[0].copy())
        )
        snap["reward"] = np.zeros(env.n_robots) if reward is None else reward
        seen.append(snap)

    keep()
    for _ in range(decisions):
        _, rew, _, _ = env.step(rng.integers(0, env.action_nvec, size=(1, env.n_robots, 4)))
        keep(rew[0])
    return seen


def same_frame(frame, snap):
    for key in SNAPSHOT_KEYS:
        want = snap[key].astype(np.float32) if snap[key].dtype.kind == "f" else snap[key]
        np.testing.assert_array_equal(frame[key], want, err_msg=key)
    assert frame["step"] == snap["step"]
    np.testing.assert_array_equal(frame["walls"], snap["walls"])
    np.testing.assert_array_equal(frame["reward"], np.asarray(snap["reward"], np.float32))
    if snap["isms"] is None:
        assert frame["isms"] is None
    else:  # (N, L, d, d) or the one matrix every robot got
        np.testing.assert_array_equal(frame["isms"], np.broadcast_to(snap["isms"], frame["isms"].shape))


@pytest.mark.parametrize(
    "mode, comm",
    [
        ("shared", CommConfig(drop=0.4, delay=2, broadcast_drop=0.3)),  # every robot its own matrix
        ("shared", None),
        ("global", None),
        ("local", None),
    ],
)
def test_a_recording_reads_back_as_the_world_was(tmp_path, mode, comm):
    env = make_env(mode, comm)
    rec = Recorder("live", policy={"name": "random"})
    seen = play(env, rec, 70, np.random.default_rng(0))  # across an episode's end (60)
    path = rec.save(tmp_path / "r.npz")
    back = load_recording(path)
    assert len(back) == 71 and back.labels == ["live"]
    meta = back.floors[0]
    assert (meta["mode"], meta["layout"], meta["floor"], meta["policy"]) == (mode, "open", 100.0, {"name": "random"})
    assert back.meta["version"] == VERSION
    for i in (0, 1, 35, 59, 60, 61, 70, -1):
        same_frame(back.frame(i), seen[i])
    assert back.frame(60)["step"] == 0 and back.frame(59)["step"] == 59  # a new episode at 60
    ep = back.frame(59)["episode"]
    assert ep["reward"] == pytest.approx(np.sum([s["reward"] for s in seen[1:60]], axis=0), abs=1e-4)
    if comm is not None:
        isms = back.array("ism")
        assert not all(np.array_equal(isms[t, 0], isms[t, 1]) for t in range(71))  # robots got different ones
    assert ("f0/ism" in back._a) == (mode != "local") and (mode == "local" or back.array("ism").dtype == np.uint8)
    with pytest.raises(IndexError):
        back.frame(71)


def test_a_thousand_decisions_of_four_robots_are_well_under_ten_megabytes(tmp_path):
    env = make_env("shared", n_robots=4, episode_length=1000)
    rec = Recorder("long")
    play(env, rec, 1000, np.random.default_rng(1))
    size = rec.save(tmp_path / "long.npz").stat().st_size
    print(f"1000 decisions of 4 robots, shared mode: {size / 1e6:.2f} MB")
    assert len(load_recording(tmp_path / "long.npz")) == 1001 and size < 10e6


def test_team_and_item_edits_are_recorded_across_and_a_new_layout_is_refused(tmp_path):
    env = make_env("shared", n_robots=3)
    rec = Recorder("edited")
    rng = np.random.default_rng(2)
    seen = play(env, rec, 5, rng)
    env.set_team_size(5)
    seen += play(env, rec, 5, rng)
    for k in range(12):  # more packages than the slots: the slots grow
        env.place_item(0, "package", (-40.0 + 6 * k, 30.0))
    env.remove_robot(0, 1)
    seen += play(env, rec, 5, rng)
    with pytest.raises(
        UserError,
        match=r"the layout changed \(open -> office\) during the recording of edited: "
        r"save it and start a new one",
    ):
        env.set_layout("office")
        rec.add(env, 0)
    back = load_recording(rec.save(tmp_path / "edited.npz"))
    assert len(back) == len(seen) == 18
    assert [len(back.frame(i)["robots"]) for i in (0, 5, 6, 11, 12, 17)] == [3, 3, 5, 5, 4, 4]
    for i, snap in enumerate(seen):
        same_frame(back.frame(i), snap)
    assert back.array("packages").shape[1] > 25


def test_an_arena_records_every_floor_in_lockstep(tmp_path, theatre_sweep):
    torch.set_num_threads(1)
    es = {e.name: e for e in scan([theatre_sweep])}
    arena = Arena([load_player(es["open_shared_seed0"]), load_player(es["greedy (open_seed0)"])], seed=5)
    arena.run(3)
    arena.start_recording()
    seen = [arena.snapshots()]
    for _ in range(20):
        arena.step()
        seen.append(arena.snapshots())
    back = load_recording(arena.save_recording(tmp_path / "arena.npz"))
    assert len(back) == 21 and back.labels == ["open_shared_seed0", "greedy (open_seed0)"]
    assert [f["policy"]["kind"] for f in back.floors] == ["trained", "scripted"]
    for i in (0, 10, 20):
        for k in range(2):
            snap = {**seen[i][k], "reward": back.frame(i, k)["reward"]}
            same_frame(back.frame(i, k), snap)
    assert back.frame(20, 1)["isms"] is None and back.floors[1]["mode"] == "local"


def corrupt_cases(good: bytes):
    def with_meta(change):
        z = np.load(io.BytesIO(good))
        arrays = {k: z[k] for k in z.files}
        meta = json.loads(arrays["meta"].tobytes())
        change(meta)
        arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        return buf.getvalue()

    def without(name):
        z = np.load(io.BytesIO(good))
        buf = io.BytesIO()
        np.savez_compressed(buf, **{k: z[k] for k in z.files if k != name})
        return buf.getvalue()

    def flip_bytes(data):
        data = bytearray(data)
        for k in range(len(data) // 2, len(data) // 2 + 64):
            data[k] ^= 0xFF
        return bytes(data)

    plain = io.BytesIO()
    np.savez(plain, x=np.zeros(3))
    return [
        (good[: len(good) // 2], "is not a readable ism-lab recording: corrupt or truncated"),
        (flip_bytes(good), "is not a readable ism-lab recording: corrupt or truncated"),
        (b"hello, not a zip", "is not a readable ism-lab recording: corrupt or truncated"),
        (plain.getvalue(), "is not a readable ism-lab recording: it has no ism-lab metadata"),
        (with_meta(lambda m: m.update(format="something-else")), "format 'something-else', not 'ism-lab-recording'"),
        (
            with_meta(lambda m: m.update(version=VERSION + 1, ism_lab="9.9")),
            f"was written in recording format version {VERSION + 1} \\(by ism-lab 9.9\\); this ism-lab reads version "
            f"{VERSION}",
        ),
        (without("f0/robots"), "floor 0 lacks robots"),
        (with_meta(lambda m: m.update(decisions=99)), "do not fit 99 decisions of 4 robots"),
    ]


def test_a_corrupt_foreign_or_other_version_file_is_refused_with_one_message(tmp_path):
    env = make_env("shared")
    rec = Recorder("x")
    play(env, rec, 5, np.random.default_rng(0))
    good = rec.save(tmp_path / "good.npz").read_bytes()
    assert zipfile.is_zipfile(tmp_path / "good.npz")
    for k, (data, needle) in enumerate(corrupt_cases(good)):
        path = tmp_path / f"bad{k}.npz"
        path.write_bytes(data)
        with pytest.raises(UserError, match=needle) as err:
            load_recording(path)
        assert "\n" not in str(err.value)
    with pytest.raises(UserError, match="no recording at"):
        load_recording(tmp_path / "missing.npz")
    with pytest.raises(UserError, match="a recording is a .npz file, got r.mp4"):
        rec.save(tmp_path / "r.mp4")
    with pytest.raises(UserError, match="nothing to save"):
        save_recording(tmp_path / "empty.npz", [Recorder("empty")])
    with pytest.raises(UserError, match="lies inside the watched folder"):
        rec.save(tmp_path / "runs" / "r.npz", watched=[tmp_path / "runs"])
    frame = load_recording(tmp_path / "good.npz").frame(2)
    with pytest.raises(ValueError, match="read-only"):
        frame["robots"][0, 0] = 99.0  # a replay cannot change the recording it shows
    assert not (tmp_path / "r.mp4").exists() and not (tmp_path / "empty.npz").exists()
