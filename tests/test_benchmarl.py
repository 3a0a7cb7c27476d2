"""ISM Lab inside BenchMARL: the TorchRL env over BatchEnv (specs, the joint action, the
auto-reset handed to TorchRL as final observation + partial reset), BenchMARL's MAPPO
training on the open warehouse for a few iterations, and `ism-lab bench benchmarl`.
Skipped only where the optional extra is not installed (CI installs it: setup.sh --test)."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
EXTRA = all(importlib.util.find_spec(m) is not None for m in ("benchmarl", "torchrl", "tensordict"))
needs_extra = pytest.mark.skipif(not EXTRA, reason='needs the benchmarl extra: pip install -e ".[benchmarl]"')


@pytest.fixture
def threads():
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@needs_extra
def test_the_joint_action_is_every_branch_combination_once():
    from ism_lab.env import ACTION_NVEC
    from ism_lab.env.torchrl_env import JOINT_TO_BRANCHES, N_JOINT

    assert N_JOINT == 54 and JOINT_TO_BRANCHES.shape == (54, 4)
    assert len({tuple(r) for r in JOINT_TO_BRANCHES}) == 54 and np.all(JOINT_TO_BRANCHES < ACTION_NVEC)
    j = np.arange(54)
    assert np.array_equal(np.ravel_multi_index(JOINT_TO_BRANCHES.T, tuple(ACTION_NVEC)), j)
    assert JOINT_TO_BRANCHES[((1 * 3 + 2) * 3 + 0) * 2 + 1].tolist() == [1, 2, 0, 1]  # forward, left, -, laser


@needs_extra
@pytest.mark.parametrize("mode, actions, state", [("shared", "joint", None), ("local", "branches", "team")])
def test_the_torchrl_env_is_batch_env_step_for_step(mode, actions, state):
    import torch
    from torchrl.envs.utils import check_env_specs

    from ism_lab.config import load_experiment
    from ism_lab.env import BatchEnv
    from ism_lab.env.torchrl_env import JOINT_TO_BRANCHES, make_torchrl_env

    cfg = load_experiment(None, overrides={"world.episode_length": 3, "mode": mode})
    check_env_specs(make_torchrl_env(cfg, n_envs=2, seed=5, actions=actions, state=state))
    env = make_torchrl_env(cfg, n_envs=2, seed=5, actions=actions, state=state)
    assert env.batch_size == (2,) and env.full_done_spec["truncated"].shape == (2, 1)
    obs_spec = env.full_observation_spec_unbatched
    assert obs_spec["robots", "observation"].shape == (4, 508 if mode == "local" else 808)
    assert ("state" in obs_spec.keys()) == (state is not None)
    if state:
        assert obs_spec["state"].shape == (8 * 4 + (300 if mode != "local" else 0),)
    twin = BatchEnv(cfg.world, cfg.ism, layout="open", mode=mode, n_envs=2, n_robots=4, seed=5)

    td = env.reset()
    first = twin.reset()
    assert np.array_equal(td["robots", "observation"].numpy(), first)
    g = torch.Generator().manual_seed(0)
    ended = 0
    for _ in range(7):  # two episode ends (3 decisions each), then one more step
        if actions == "joint":
            action = torch.randint(0, 54, (2, 4), generator=g)
            branches = JOINT_TO_BRANCHES[action.numpy()]
        else:
            action = torch.stack([torch.randint(0, n, (2, 4), generator=g) for n in (3, 3, 3, 2)], -1)
            branches = action.numpy()
        td["robots", "action"] = action
        td, td_next = env.step_and_maybe_reset(td)
        obs, reward, done, info = twin.step(branches)
        nxt = td["next"]
        assert np.array_equal(nxt["robots", "reward"].numpy()[..., 0], reward)
        assert np.array_equal(nxt["done"].numpy()[:, 0], done) and np.array_equal(nxt["truncated"].numpy()[:, 0], done)
        assert not nxt["terminated"].any()  # episodes end only by the time limit
        expect_next = obs.copy()
        if done.any():
            ended += 1
            expect_next[done] = info["final_obs"]  # TorchRL bootstraps from the last observation
        assert np.array_equal(nxt["robots", "observation"].numpy(), expect_next)
        # ... and acts next on the first observation of the next episode (the partial reset)
        assert np.array_equal(td_next["robots", "observation"].numpy(), obs)
        if state:
            assert np.array_equal(nxt["state"].numpy(), env.state_fn(expect_next))
            assert np.array_equal(td_next["state"].numpy(), env.state_fn(obs))
        td = td_next
    assert ended == 2


@needs_extra
def test_an_unknown_action_or_state_or_task_key_is_refused():
    from ism_lab.config import load_experiment
    from ism_lab.env.torchrl_env import make_torchrl_env
    from ism_lab.errors import UserError
    from ism_lab.integrations.benchmarl_task import IsmLabTask

    cfg = load_experiment(None)
    with pytest.raises(UserError, match="unknown actions 'flat'"):
        make_torchrl_env(cfg, n_envs=1, actions="flat")
    with pytest.raises(UserError, match="unknown state 'full'"):
        make_torchrl_env(cfg, n_envs=1, state="full")
    with pytest.raises(UserError, match="unknown ISM Lab task key"):
        IsmLabTask.OPEN.get_task({"robots": 3})


@needs_extra
@pytest.mark.parametrize("state", [None, "team"])
def test_benchmarl_mappo_trains_on_the_open_warehouse(tmp_path, threads, state):
    from ism_lab.integrations.benchmarl_task import GROUP, IsmLabTask, Recorder, mappo_experiment

    task = IsmLabTask.OPEN.get_task({"mode": "shared", "state": state, "overrides": {"world.episode_length": 16}})
    recorder = Recorder()
    experiment = mappo_experiment(
        task,
        tmp_path,
        max_iters=3,
        seed=1,
        callbacks=[recorder],
        experiment={
            "on_policy_collected_frames_per_batch": 128,
            "on_policy_n_envs_per_worker": 4,
            "on_policy_minibatch_size": 64,
            "on_policy_n_minibatch_iters": 2,
            "evaluation_episodes": 2,
        },
    )
    assert experiment.group_map == {GROUP: ["robot_0", "robot_1", "robot_2", "robot_3"]}
    assert (experiment.state_spec is None) == (state is None)  # the critic: all observations, or the state
    assert experiment.action_spec[GROUP, "action"].space.n == 54
    experiment.run()
    assert experiment.n_iters_performed == 3 and experiment.total_frames == 3 * 128 == recorder.frames
    assert len(recorder.losses) == 3 and recorder.finite(), (recorder.rewards, recorder.losses)
    assert np.isfinite(experiment.mean_return)  # 32 steps per world per batch: two episodes of 16 ended


@needs_extra
def test_bench_benchmarl_prints_both_sides(capsys, threads):
    from ism_lab.cli import main

    small = ["--set", "ppo.buffer_size=512", "--set", "ppo.batch_size=256", "--set", "ppo.time_horizon=32"]
    assert main(["bench", "benchmarl", "--modes", "local", "--iters", "1", "--seconds", "0.5", "--json", *small]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    bm, ours = rows
    assert bm["side"] == "benchmarl_mappo" and ours["side"] == "ism_lab_ppo"
    assert bm["mode"] == ours["mode"] == "local" and bm["n_envs"] == ours["n_envs"] == 4
    # matched: the same rollout (4 worlds x 32 steps x 4 robots) and minibatch (256 agent samples)
    assert bm["batch_agent_steps"] == ours["batch_agent_steps"] == 512
    assert bm["minibatch_agent_steps"] == ours["minibatch_agent_steps"] == 256 and bm["epochs"] == ours["epochs"]
    assert bm["agent_steps"] == 512 and bm["agent_steps_per_s"] > 0 and ours["agent_steps_per_s"] > 0


def test_without_the_extra_the_bench_names_the_pip_command():
    code = (
        "import sys; sys.modules['benchmarl'] = None; from ism_lab.cli import main; "
        "sys.exit(main(['bench', 'benchmarl', '--modes', 'local']))"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "needs BenchMARL, an optional extra" in r.stderr and 'pip install -e ".[benchmarl]"' in r.stderr
    assert r.stdout == ""


def _torchvision_imports() -> bool:
    try:
        import torchvision  # noqa: F401
    except Exception:  # PyPI's torchvision is a CUDA build: with the CPU torch it cannot load
        return False
    return True


@needs_extra
def test_benchmarl_films_its_evaluation_of_our_task_with_its_csv_logger(tmp_path, threads):
    import torch

    from ism_lab.integrations.benchmarl_task import IsmLabTask, mappo_experiment

    task = IsmLabTask.OPEN.get_task({"mode": "shared", "n_robots": 2, "overrides": {"world.episode_length": 6}})
    experiment = mappo_experiment(
        task,
        tmp_path,
        max_iters=1,
        seed=1,
        experiment={
            "on_policy_collected_frames_per_batch": 24,
            "on_policy_n_envs_per_worker": 2,
            "on_policy_minibatch_size": 24,
            "on_policy_n_minibatch_iters": 1,
            "evaluation_episodes": 1,
            "evaluation": True,
            "render": True,
            "evaluation_interval": 24,
            "loggers": ["csv"],
        },
    )
    mp4 = _torchvision_imports()
    if not mp4:
        # BenchMARL's csv logger writes mp4 through torchvision.io; where torchvision cannot
        # load, the same logger's own tensor format (a .pt of the video), set on its writer
        for logger in experiment.logger.loggers:
            logger.experiment.video_format = "pt"
    experiment.run()
    videos = list(tmp_path.rglob("videos/eval_video_*"))
    assert len(videos) == 1, sorted(map(str, tmp_path.rglob("*")))
    assert videos[0].suffix == (".mp4" if mp4 else ".pt") and videos[0].stat().st_size > 10_000
    if not mp4:
        video = torch.load(videos[0])  # (1, T, 3, H, W): 5 decisions of the first evaluation episode
        assert video.dtype == torch.uint8 and video.shape[:3] == (1, 5, 3)
        env = task.get_env_fun(1, False, 1, "cpu")()
        env.reset()
        assert tuple(video.shape[3:]) == env.render().shape[:2]
        assert any(not torch.equal(video[0, 0], video[0, t]) for t in range(1, 5))  # the robots move
