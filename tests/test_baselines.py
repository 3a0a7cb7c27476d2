"""MAPPO and CommNet (issue 19, docs/BASELINES.md) everywhere a mode works: what each
observes and sends, the training they get (the update sees the forward pass the robots
acted with; the same seed gives the same run), any team size, evaluation, ONNX, the
theatre (render, arena, recordings), the PettingZoo env, the sweep files, the bench, and
the refusals."""

import json
import math

import numpy as np
import onnxruntime as ort
import pytest
import torch

from ism_lab.cli import main
from ism_lab.config import CommConfig, load_experiment
from ism_lab.env import BatchEnv, parallel_env
from ism_lab.errors import UserError
from ism_lab.ism.bandwidth import headline, radio_bytes
from ism_lab.ism.relay import Relay
from ism_lab.methods import MODES
from ism_lab.rl.evaluate import TrainedPolicy, evaluate_run, load_run, rollout_totals
from ism_lab.rl.networks import CommNetActorCritic, make_network
from ism_lab.rl.normalise import RunningMeanStd
from ism_lab.rl.ppo import train
from ism_lab.rl.rollout import Collector, Rollout
from ism_lab.rl.runs import RunDir
from ism_lab.rl.trainer import Trainer
from ism_lab.rl.update import ppo_update

# 3 robots x 4 worlds x 32 decisions = 384 agent steps per update, minibatches of 32 teams
TINY = {
    "world.n_robots": 3,
    "world.episode_length": 100,
    "ppo.n_envs": 4,
    "ppo.time_horizon": 32,
    "ppo.batch_size": 96,
    "ppo.summary_freq": 384,
    "ppo.checkpoint_interval": 768,
}
NEW = ("mappo", "commnet")


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def trained(name, mode, steps=768, **extra):
    cfg = load_experiment(None, overrides={**TINY, "mode": mode, "ppo.max_steps": steps, **extra})
    run = RunDir(name)
    run.create(cfg.model_dump(mode="json"))
    return cfg, run, train(cfg, run, progress=False)


def env_of(mode, n_envs=2, n_robots=3, seed=0, **overrides):
    cfg = load_experiment(None, overrides={"mode": mode, **overrides})
    return cfg, BatchEnv(
        cfg.world, cfg.ism, layout="office", mode=mode, n_envs=n_envs, n_robots=n_robots, seed=seed, comm=cfg.comm
    )


def walk(env, steps=5, seed=0):
    rng = np.random.default_rng(seed)
    obs = env.reset()
    for _ in range(steps):
        obs, *_ = env.step(rng.integers(0, env.action_nvec, size=(env.n_envs, env.n_robots, 4)))
    return obs


# ----------------------------------------------------------------------------- the table of modes


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "--mode", "hybrid", "--steps", "10"],
        ["bench", "train", "--modes", "local", "hybrid"],
        ["reproduce", "--quick", "--modes", "hybrid", "--plan"],
    ],
)
def test_an_unknown_mode_gets_the_list(argv, capsys, in_tmp):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "unknown mode 'hybrid'" in err and "local, global, shared, mappo, commnet" in err
    assert not (in_tmp / "runs").exists()
    with pytest.raises(UserError, match="use one of: local, global, shared, mappo, commnet"):
        BatchEnv(load_experiment().world, load_experiment().ism, mode="hybrid")
    assert MODES == ("local", "global", "shared", "mappo", "commnet")


# ----------------------------------------------------------------------------- MAPPO


@pytest.mark.parametrize("encoder, shared_trunk", [("cnn", True), ("mlp", True), ("cnn", False)])
def test_mappo_the_critic_alone_reads_ism_global(encoder, shared_trunk):
    cfg, env = env_of("mappo", **{"ppo.encoder": encoder, "ppo.shared_trunk": shared_trunk})
    obs = walk(env)
    local = 500 + 8
    assert env.obs_dim == local + 300 and env.obs_layout["ism"] is None and env.obs_layout["critic_ism"] == [3, 10, 10]
    np.testing.assert_array_equal(obs[:, :, local:], np.repeat(env.ism("global").reshape(2, 1, -1), 3, axis=1))
    net = make_network(cfg.ppo, env.obs_layout, env.action_nvec, "mappo")
    assert net.actor_dim == local
    x = torch.from_numpy(obs.reshape(6, -1))
    logits, value = net(x)
    blank = x.clone()
    blank[:, local:] = torch.rand(6, 300) * 5  # another map: the policy acts the same, the critic judges otherwise
    logits2, value2 = net(blank)
    torch.testing.assert_close(logits2, logits, rtol=0, atol=0)
    assert not torch.allclose(value2, value)
    torch.testing.assert_close(net.logits(x[:, :local]), logits, rtol=0, atol=0)  # the policy needs no map at all


# ----------------------------------------------------------------------------- CommNet's radio


def test_the_relay_follows_the_network_model():
    others = ~np.eye(4, dtype=bool)
    assert (Relay(CommConfig(), 2, 4).tick() == others).all()  # perfect: every teammate
    off = Relay(CommConfig(offline=[1]), 2, 4).tick()
    assert not off[:, 1].any() and not off[:, :, 1].any()  # offline: neither sends nor hears
    assert (off[:, [0, 2, 3]][:, :, [0, 2, 3]] == ~np.eye(3, dtype=bool)).all()
    assert not Relay(CommConfig(delay=3), 2, 4).tick().any()  # late: lost for its decision
    assert not Relay(CommConfig(drop=1.0), 2, 4).tick().any()
    assert not Relay(CommConfig(broadcast_drop=1.0), 2, 4).tick().any()
    lossy = Relay(CommConfig(drop=0.5), 200, 4, seed=3)
    links = lossy.tick()
    sent = links.any(axis=1)  # (E, senders) heard by someone
    # a lost message is lost for every teammate: a sender is heard by all others or none
    assert ((links.sum(axis=1) == 3) | (links.sum(axis=1) == 0)).all()
    assert 0.35 < sent.mean() < 0.65
    again = Relay(CommConfig(drop=0.5), 200, 4, seed=3).tick()
    assert (again == links).all()  # seeded
    dropped_relay = Relay(CommConfig(broadcast_drop=0.5), 200, 4, seed=1).tick()
    assert ((dropped_relay.sum(axis=2) == 3) | (dropped_relay.sum(axis=2) == 0)).all()  # a robot hears all or none


def test_commnet_hears_only_the_teammates_whose_messages_arrive():
    torch.manual_seed(0)
    cfg, env = env_of("commnet", n_envs=1, n_robots=3)
    net = make_network(cfg.ppo, env.obs_layout, env.action_nvec, "commnet")
    assert isinstance(net, CommNetActorCritic) and net.team and env.obs_dim == 508
    obs = torch.from_numpy(walk(env).reshape(3, -1))
    links = torch.tensor([[[False, False, True], [True, False, True], [False, False, False]]])
    base = net.logits(obs, links)
    moved = obs.clone()
    moved[2] = torch.rand(508)  # robot 2 sees something else
    changed = (net.logits(moved, links) - base).abs().amax(dim=1)
    assert changed[0] > 0 and changed[1] > 0  # robots 0 and 1 hear robot 2
    moved = obs.clone()
    moved[1] = torch.rand(508)
    changed = (net.logits(moved, links) - base).abs().amax(dim=1)
    assert changed[0] == 0 and changed[2] == 0  # no one hears robot 1
    # a robot that hears no one reads zeros: the same as a robot alone in its team
    alone = net.logits(obs[2:3], torch.zeros(1, 1, 1, dtype=torch.bool))
    torch.testing.assert_close(alone, base[2:3], rtol=0, atol=1e-6)
    # and nothing depends on the team size
    for n in (1, 2, 5, 16):
        x = torch.rand(2 * n, 508)
        assert net(x, torch.ones(2, n, n, dtype=torch.bool) & ~torch.eye(n, dtype=torch.bool))[0].shape == (2 * n, 11)


def test_the_commnet_update_sees_the_forward_pass_the_robots_acted_with():
    """Minibatches keep a world's robots of one decision together, with the links they
    acted with: recomputed before any step (learning rate 0) every ratio is 1, over a
    network where half the messages are lost."""
    torch.manual_seed(0)
    cfg, env = env_of("commnet", n_envs=6, n_robots=4, **{"comm.drop": 0.5, "comm.offline": [2]})
    net = make_network(cfg.ppo, env.obs_layout, env.action_nvec, "commnet")
    with torch.no_grad():
        net.actor_head.weight.mul_(300.0)  # a decided policy: what it heard shows in its actions
    norm = RunningMeanStd()
    collector = Collector(env, net, norm, 0.99, "cpu")
    buf = collector.collect(Rollout.allocate(16, 24, env.obs_dim, 4, "cpu", team=(6, 4)))
    assert buf.links.shape == (16, 6, 4, 4) and not buf.links[:, :, 2].any() and buf.links.any()
    opt = torch.optim.Adam(net.parameters(), lr=0.0)
    pc = cfg.ppo.model_copy(update={"batch_size": 32})  # 8 teams of 4 per minibatch
    stats = ppo_update(net, opt, collector.dist, norm, buf, pc, 0.2, 0.0)
    assert stats.approx_kl < 1e-7 and stats.clip_fraction == 0.0
    # with the links of other decisions the same actions would be less likely: the check is sharp
    wrong = buf.links.roll(1, dims=0)
    lp, _ = collector.dist.log_prob_entropy(net.logits(buf.obs[3], wrong[3]), buf.actions[3])
    assert (buf.logprobs[3] - lp).abs().max() > 1e-3


# ----------------------------------------------------------------------------- training


@pytest.mark.parametrize("mode", NEW)
def test_same_seed_same_run(in_tmp, mode):
    skip = {"wall_time", "steps_per_s"}
    outs = []
    for name, seed in (("a", 7), ("b", 7), ("c", 8)):
        _, run, result = trained(f"{mode}_{name}", mode, steps=1536, seed=seed, **{"comm.drop": 0.3})
        assert result["status"] == "completed" and result["skipped_updates"] == 0
        outs.append([{k: v for k, v in r.items() if k not in skip} for r in run.read_metrics()])
    assert len(outs[0]) == 4 and any(math.isfinite(r["avg_reward"]) for r in outs[0])
    np.testing.assert_equal(outs[0], outs[1])
    assert outs[2] != outs[0]


@pytest.mark.parametrize("mode", NEW)
def test_any_team_size_evaluates_and_exports(in_tmp, mode):
    cfg, run, _ = trained(f"{mode}_teams", mode, **{"world.n_robots": 2})
    rows = list(evaluate_run(f"{mode}_teams", robots=(1, 3, 5, 16), steps=20, n_envs=2, baselines=()))
    assert {r["n_robots"] for r in rows} == {1, 3, 5, 16} and all(np.isfinite(r["team_score"]) for r in rows)
    assert main(["export-onnx", "--run", f"runs/{mode}_teams"]) == 0
    _, net, _ = load_run(f"{mode}_teams")
    session = ort.InferenceSession(str(run.onnx_path), providers=["CPUExecutionProvider"])
    for n in (1, 3, 5):
        _, env = env_of(mode, n_envs=2, n_robots=n)
        obs = walk(env, seed=n)
        x = torch.from_numpy(obs.reshape(2 * n, -1))
        if mode == "commnet":
            ref = net.logits(x, torch.from_numpy(env.links)).detach().numpy().reshape(2, n, -1)
            logits, _ = session.run(None, {"obs": obs, "links": env.links.astype(np.float32)})
        else:  # the policy alone, on the local part: the critic's ISM-Global stays out of the file
            ref = net(x)[0].detach().numpy()
            logits, _ = session.run(None, {"obs": obs.reshape(2 * n, -1)[:, :508]})
        np.testing.assert_allclose(logits, ref, rtol=1e-4, atol=1e-5)


def test_a_checkpoint_of_one_method_is_refused_as_another(in_tmp, capsys):
    cfg, run, _ = trained("mappo_run", "mappo")
    state = run.load_last_checkpoint()
    as_commnet = cfg.model_copy(update={"mode": "commnet"})
    with pytest.raises(UserError, match=r"holds a MAPPO \(mappo\) policy, not CommNet \(commnet\)"):
        Trainer(as_commnet, RunDir("elsewhere"), checkpoint=state)
    # eval and export of a run whose config says another method
    text = (run.path / "config.yaml").read_text().replace("mode: mappo", "mode: shared")
    (run.path / "config.yaml").write_text(text)
    assert main(["eval", "--run", "runs/mappo_run", "--steps", "10", "--robots", "3"]) == 2
    assert "holds a MAPPO (mappo) policy, not ISM-Shared (shared)" in capsys.readouterr().err
    # the dashboard's Load: a CommNet session offered the MAPPO checkpoint
    from ism_lab.dashboard.training_session import TrainingSession

    session = TrainingSession(load_experiment(None, overrides={**TINY, "mode": "commnet"}), in_tmp / "runs")
    with pytest.raises(UserError, match=r"MAPPO \(mappo\) policy, not CommNet \(commnet\)"):
        session.load_checkpoint(state[1])
    session.close("stopped")


def test_commnet_says_what_comm_settings_it_cannot_honour(in_tmp, capsys):
    # training over a network where no message arrives in its decision: refused, nothing written
    assert main(["train", "--mode", "commnet", "--set", "comm.delay=2", "--steps", "10", "--run-dir", "late"]) == 2
    err = capsys.readouterr().err
    assert "mode commnet cannot learn its messages" in err and "comm.delay 2" in err and "late one is lost" in err
    assert not (in_tmp / "runs" / "late").exists()
    # a trained CommNet evaluated there: its robots hear no one, and `eval` says so
    cfg, run, _ = trained("commnet_run", "commnet")
    late = cfg.model_copy(update={"comm": CommConfig(delay=5, max_age=3)})
    _, net, _ = load_run("commnet_run")
    row = rollout_totals(TrainedPolicy(net), late, layout="open", mode="commnet", n_robots=3, steps=20, n_envs=2)
    assert np.isfinite(row["team_score"])
    env = BatchEnv(late.world, late.ism, mode="commnet", n_envs=2, n_robots=3, comm=late.comm)
    env.reset()
    assert not env.links.any()
    (run.path / "config.yaml").write_text((run.path / "config.yaml").read_text().replace("delay: 0", "delay: 5"))
    assert main(["eval", "--run", "runs/commnet_run", "--steps", "10", "--robots", "3", "--no-baselines"]) == 0
    err = capsys.readouterr().err
    assert "note: comm.delay 5: late messages are lost" in err


def test_commnet_needs_a_second_layer_and_one_trunk():
    with pytest.raises(UserError) as err:
        load_experiment(None, overrides={"mode": "commnet", "ppo.num_layers": 1})
    # the reason on a line of its own, without pydantic's prefix or the whole experiment
    # it was checked on (which the message once ended with, some 1,500 characters)
    assert str(err.value).splitlines()[1:] == [
        "  (top level): mode commnet needs ppo.num_layers >= 2 (the message of "
        "the first layer is read by the second), got 1"
    ]
    with pytest.raises(UserError, match="mode commnet needs ppo.shared_trunk true"):
        load_experiment(None, overrides={"mode": "commnet", "ppo.shared_trunk": False})


# ----------------------------------------------------------------------------- around the methods


def test_the_dashboard_trains_and_shows_the_new_modes(tmp_path):
    from ism_lab.dashboard.live_world import LiveWorld
    from ism_lab.dashboard.settings import MODE_LABELS, load_dashboard_config
    from ism_lab.dashboard.training_session import TrainingSession

    assert tuple(MODE_LABELS) == MODES
    assert load_dashboard_config(overrides={"mode": "commnet", "start_modes": ["mappo", "commnet"]}).mode == "commnet"
    live = LiveWorld(load_experiment(None, overrides=TINY), layout="open", mode="shared", n_robots=3, seed=0)
    for mode in NEW:
        cfg = load_experiment(None, overrides={**TINY, "mode": mode, "ppo.max_steps": 10_000})
        session = TrainingSession(cfg, tmp_path / "runs")
        session.update()
        net = session.trainer.net
        live.set_mode(mode)  # the Mode control: same world, this mode's policy
        live.load_weights(mode, net.spec(), net.state_dict(), session.counters.steps)
        live.set_team_size(5)  # a team the policy never saw
        live.step(3)
        assert live.nets[mode].spec()["method"] == mode and live.hub_view() is None
        session.close("stopped")
    assert live.decisions == 6 and live.mode == "commnet" and live.env.links.shape == (1, 5, 5)


def test_the_theatre_plays_films_and_pits_the_new_modes(in_tmp, capsys):
    """What a sweep trains can be watched: `ism-lab render` plays MAPPO and CommNet side by
    side (the catalog's players, as the dashboard's Runs and Arena tabs use them), a team
    size they never saw included. (The players once refused MAPPO, counting its
    observation without the critic's map, and ran CommNet without who hears whom.)"""
    import imageio.v3 as iio

    from ism_lab.theatre.recording import received_isms

    from ism_lab.theatre.catalog import scan_path
    from ism_lab.theatre.players import load_player
    from ism_lab.theatre.recording import floor_meta

    trained("mappo_watch", "mappo")
    trained("commnet_watch", "commnet", **{"comm.drop": 0.3})
    out = in_tmp / "both.gif"
    assert (
        main(
            [
                "render",
                "--run",
                "runs/mappo_watch",
                "--compare",
                "runs/commnet_watch",
                "--robots",
                "4",
                "--decisions",
                "6",
                "--out",
                str(out),
            ]
        )
        == 0
    ), capsys.readouterr().err
    video = iio.imread(out)
    assert video.shape[0] == 7 and not np.array_equal(video[0], video[-1])  # the start, then 6 decisions
    # a recording or replay shows the matrix the robots acted on: these robots act on none
    # (MAPPO's map is its critic's, in training), where ISM-Global's robots all get the full one
    for mode in NEW:
        _, env = env_of(mode)
        walk(env, steps=2)
        assert received_isms(env) is None, mode
    _, env = env_of("global")
    walk(env, steps=2)
    np.testing.assert_array_equal(received_isms(env), np.broadcast_to(env.ism("global")[0], (3, 3, 10, 10)))
    # CommNet's messages go over the network model, so its run is listed and described
    # with the network it trained over (as ISM-Shared's are); MAPPO's robots send nothing
    for name, drop in (("commnet_watch", 0.3), ("mappo_watch", None)):
        entry = next(e for e in scan_path(in_tmp / "runs" / name) if e.name == name)
        player = load_player(entry)
        meta = floor_meta(player.make_env(), name)
        if drop is None:
            assert entry.comm == {} and player.describe()["comm"] is None and meta["comm"] is None
        else:
            assert entry.comm["drop"] == player.describe()["comm"]["drop"] == meta["comm"]["drop"] == drop


def test_the_pettingzoo_env_runs_the_new_modes():
    env = parallel_env(layout="open", n_robots=3, mode="mappo", seed=1)
    obs, _ = env.reset()
    assert env.observation_space("robot_0").shape == (808,)
    np.testing.assert_array_equal(obs["robot_1"][508:], env.state().ravel())
    from ism_lab.env.parallel import IsmParallelEnv

    cfg = load_experiment()
    env = IsmParallelEnv(cfg.world, cfg.ism, n_robots=3, mode="commnet", seed=1, comm=CommConfig(offline=[2]))
    obs, infos = env.reset()
    assert infos["robot_0"]["hears"].tolist() == [False, True, False]
    assert not infos["robot_2"]["hears"].any()
    obs, rew, term, trunc, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
    assert set(infos) == {"robot_0", "robot_1", "robot_2"} and infos["robot_1"]["hears"].tolist() == [
        True,
        False,
        False,
    ]


def test_bytes_per_robot_per_decision():
    ism = load_experiment().ism
    assert headline("local", ism, 16) == headline("mappo", ism, 16) == 0
    assert headline("global", ism, 16) == 600  # the hub's broadcast: 3 x 10 x 10 uint16
    assert radio_bytes("shared", ism, 16, items_seen=2) == {"upload": 16 + 2 * 10, "broadcast": 600}
    assert radio_bytes("commnet", ism, 16) == {"upload": 64, "broadcast": 64}
    cfg = load_experiment(None, overrides={"mode": "shared", "comm.offline": [0]})
    from ism_lab.rl.evaluate import scripted_policy

    row = rollout_totals(
        scripted_policy("greedy", cfg, 0), cfg, layout="open", mode="shared", n_robots=4, steps=40, n_envs=2
    )
    assert 0.75 * 16 <= row["upload_bytes_per_robot_decision"] < 0.75 * (16 + 10 * 35)  # robot 0 is silent
    assert row["broadcast_bytes_per_robot_decision"] == 0.75 * 600


def test_the_sweep_files_load():
    from ism_lab.config import STATIC_CONFIGS
    from ism_lab.sweep.config import load_sweep

    for name, modes in (
        ("baselines", MODES),
        ("baselines_occlusion", ("local", "shared", "mappo", "commnet")),
        ("baselines_office_occlusion10", ("local", "shared", "mappo", "commnet")),
        ("baselines_commnet_drop", ("local", "shared", "mappo", "commnet")),
        ("cnn_width", ("local", "shared")),
        ("cnn_width_base", ("local", "shared")),
    ):
        sweep = load_sweep(STATIC_CONFIGS / "experiments" / f"{name}.yaml")
        assert tuple(sweep.config.modes) == tuple(modes) and sweep.max_steps == 2_500_000
    drop = load_sweep(STATIC_CONFIGS / "experiments" / "baselines_commnet_drop.yaml").config.conditions[0]
    assert drop.modes == ["shared", "commnet"] and drop.grid["comm.delay"] == [0, 5, 20]


def test_bench_train_prints_the_modes_side_by_side(capsys):
    argv = [
        "bench",
        "train",
        "--modes",
        "shared",
        "commnet",
        "mappo",
        "--seconds",
        "0.2",
        "--robots",
        "2",
        "--set",
        "ppo.n_envs=2",
        "--set",
        "ppo.time_horizon=16",
        "--set",
        "ppo.batch_size=32",
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    table = out[out.index("mode     method") :].splitlines()
    assert "vs ISM-Shared" in table[0]
    assert [line.split()[:2] for line in table[2:5]] == [
        ["shared", "ISM-Shared"],
        ["commnet", "CommNet"],
        ["mappo", "MAPPO"],
    ]
    assert main(argv + ["--json"]) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(last["median_agent_steps_per_s"]) == {"shared", "commnet", "mappo"} and last["vs_shared"]["shared"] == 1


@pytest.mark.slow
def test_a_sweep_reports_and_compares_the_new_methods(tmp_path):
    """`reproduce` trains and evaluates MAPPO and CommNet beside Local, the report gives
    them rows in the tables, the radio table and the drop-rate figure, and `ism-lab
    compare` pairs CommNet trained over a lossy network with the perfect one's (MAPPO and
    Local have no radio: their policies are copied, and left out). ISM-Shared's rows are
    the paper sweep's, tested in test_reproduce*.py."""
    import csv
    from pathlib import Path

    quick = Path(__file__).resolve().parent.parent / "static_configs" / "experiments" / "paper_quick.yaml"
    f = tmp_path / "base.yaml"
    f.write_text(
        quick.read_text()
        .replace("name: paper_quick", "name: base")
        .replace("experiment: default.yaml", f"experiment: {quick.parent / 'default.yaml'}")
        + """
conditions:
  - grid:
      comm.drop: [0.0, 0.9]
      comm.delay: [0, 3]
    modes: [commnet]
    robots: 3
"""
    )
    common = [
        "--config",
        str(f),
        "--layouts",
        "office",
        "--modes",
        "local",
        "mappo",
        "commnet",
        "--seeds",
        "1",
        "--steps",
        "1024",
        "--cpus",
        "1",
        "--eval-steps",
        "100",
    ]
    out = tmp_path / "base"
    assert main(["reproduce", *common, "--out", str(out)]) == 0

    def rows(folder, name):
        with open(folder / "tables" / f"{name}.csv", newline="") as fh:
            return list(csv.DictReader(fh))

    assert [r["method_name"] for r in rows(out, "table1")] == ["Local-MARL", "MAPPO", "CommNet"]
    t2 = rows(out, "table2")
    assert {(r["method"], r["n_robots"]) for r in t2 if r["method"] in NEW} == {(m, n) for m in NEW for n in "345"}
    assert {r["method"]: float(r["upload_bytes"]) for r in rows(out, "radio")}["commnet"] == 64
    cond = rows(out, "conditions")
    assert {r["method"] for r in cond} == {"commnet"} and len(cond) == 4
    report = (out / "REPORT.md").read_text()
    assert "| office | CommNet | comm.drop=0.9, comm.delay=3 |" in report and "MAPPO" in report
    assert (out / "figures" / "network.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    lossy = tmp_path / "lossy"
    assert main(["reproduce", *common, "--set", "comm.drop=0.5", "--reuse", str(out), "--out", str(lossy)]) == 0
    for mode, same in (("local", True), ("mappo", True), ("commnet", False)):
        policy = f"runs/office_{mode}_seed0/policy.pt"
        assert ((lossy / policy).read_bytes() == (out / policy).read_bytes()) == same, mode
    assert main(["compare", str(out), str(lossy)]) == 0
    with open(lossy / "compare_base" / "compare.csv", newline="") as fh:
        paired = list(csv.DictReader(fh))
    assert {r["method"] for r in paired} == {"commnet"} and len(paired) == 4
    assert (
        "| office | CommNet | comm.drop=0.9, comm.delay=3 | 3 | 1 / 1 |"
        in (lossy / "compare_base" / "COMPARE.md").read_text()
    )
