"""The arena: floors built alike, stepped in lockstep. The same policy on two floors
scores the same numbers to the last digit; two policies differ, on the same world;
policies that cannot share a world are refused, naming what differs; the results table
exports as JSON and Markdown."""

import json

import numpy as np
import pytest
import torch
import yaml

from ism_lab.errors import UserError
from ism_lab.theatre.arena import Arena
from ism_lab.theatre.catalog import scan, scan_path
from ism_lab.theatre.players import Player, load_player, player_for
from theatre_fixtures import EPISODE, copy_tree, fingerprint


@pytest.fixture(autouse=True)
def one_thread():
    """As the dashboard's live world runs: a 4-robot forward pass gains nothing from
    threads, and on a busy 2-core machine a second one only waits."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def entries(sweep):
    return {e.name: e for e in scan([sweep])}


def without_labels(rows):
    return [{k: v for k, v in r.items() if k != "floor"} for r in rows]


def test_the_same_policy_on_two_floors_scores_the_same_to_the_last_digit(theatre_sweep):
    before = fingerprint(theatre_sweep)
    shared = entries(theatre_sweep)["open_shared_seed0"]
    # two players loaded separately, sampling (not the mode): only their generators agree
    arena = Arena([load_player(shared, seed=1), load_player(shared, seed=2)], seed=4)
    assert arena.labels == ["open_shared_seed0", "open_shared_seed0 (2)"]
    for _ in range(2 * EPISODE + 17):
        arena.step()
        a, b = arena.snapshots()
        for key in ("robots", "headings", "frozen", "lasers", "laser_lengths", "packages", "trash", "isms"):
            np.testing.assert_array_equal(a[key], b[key])
    board = arena.scoreboard()
    assert board[0]["episodes_finished"] == 2 and board[0]["episode_decision"] == 17
    assert without_labels(board) == without_labels(arena.scoreboard()[::-1])
    results = arena.results()
    assert len(results) == 4 and without_labels(results[:2]) == without_labels(results[2:])
    summary = arena.summary()
    assert without_labels(summary[:1]) == without_labels(summary[1:])
    assert summary[0]["avg_reward_low"] is not None  # an interval from two episodes
    assert fingerprint(theatre_sweep) == before


def test_different_policies_differ_on_the_same_world(theatre_sweep):
    es = entries(theatre_sweep)
    arena = Arena(
        [load_player(es["open_shared_seed0"]), load_player(es["greedy"]), load_player(es["random (open_seed0)"])],
        seed=0,
    )
    assert [f.env.mode for f in arena.floors] == ["shared", "shared", "local"]  # each in its own mode
    starts = []
    for t in range(EPISODE + 1):
        if t in (0, EPISODE):
            starts.append([s["robots"].copy() for s in arena.snapshots()])
        arena.step()
    for robots in starts:  # every episode starts its robots at the same places on every floor
        np.testing.assert_array_equal(robots[0], robots[1])
        np.testing.assert_array_equal(robots[0], robots[2])
    board = arena.scoreboard()
    assert len({(b["team_score"], b["packages"], b["trash"]) for b in board}) == 3
    ep = arena.results()
    assert [r["decisions"] for r in ep] == [EPISODE] * 3
    # the paper's average reward: per robot per episode, the team score over the team
    for row in ep:
        assert row["avg_reward"] == pytest.approx(row["team_score"] / row["n_robots"], abs=1e-4)
    assert board[1]["avg_reward"] == ep[1]["avg_reward"] and board[1]["episodes_finished"] == 1


def test_scripted_players_take_the_trained_world(theatre_sweep):
    es = entries(theatre_sweep)
    arena = Arena([load_player(es["greedy"]), load_player(es["open_local_seed0"])], n_robots=3)
    assert [f.env.world_cfg.episode_length for f in arena.floors] == [EPISODE, EPISODE]  # not default.yaml's
    assert [f.env.n_robots for f in arena.floors] == [3, 3] and arena.layout == "open"


def test_policies_that_cannot_share_a_world_are_refused(tmp_path, theatre_sweep, theatre_run):
    es = entries(theatre_sweep)
    local = load_player(es["open_local_seed0"])
    other = copy_tree(theatre_sweep / "runs" / "open_local_seed0", tmp_path / "runs" / "more_packages")
    cfg = yaml.safe_load((other / "config.yaml").read_text())
    cfg["world"]["n_packages"], cfg["world"]["floor"] = 30, 120.0
    (other / "config.yaml").write_text(yaml.safe_dump(cfg))
    bigger = load_player(scan_path(other)[0])
    with pytest.raises(UserError) as err:
        Arena([local, bigger])
    msg = str(err.value)
    assert msg.startswith("open_local_seed0 and more_packages cannot share a world: they differ in ")
    assert "world.floor (100.0 for open_local_seed0, 120.0 for more_packages)" in msg
    assert "world.n_packages (25 for open_local_seed0, 30 for more_packages)" in msg
    # the tiny run ends its episodes like the sweep's, but its team and layout are its own
    office = copy_tree(theatre_run, tmp_path / "office_run")
    cfg = yaml.safe_load((office / "config.yaml").read_text())
    cfg["layout"] = "office"
    (office / "config.yaml").write_text(yaml.safe_dump(cfg))
    elsewhere = load_player(scan_path(office)[0])
    with pytest.raises(
        UserError,
        match=r"trained on different layouts \(open_local_seed0: open, office_run: "
        r"office\): choose the arena's layout",
    ):
        Arena([local, elsewhere])
    assert Arena([local, elsewhere], layout="office").layout == "office"
    with pytest.raises(UserError, match="an arena has 1 to 4 floors, got 5 policies"):
        Arena([local] * 5)
    with pytest.raises(UserError, match="an arena has 1 to 4 floors, got 0"):
        Arena([])
    with pytest.raises(UserError, match="unknown layout 'moon'"):
        Arena([local, local], layout="moon")


def test_a_policy_is_refused_by_a_world_it_was_not_trained_for(tmp_path, theatre_sweep):
    es = entries(theatre_sweep)
    local, shared = load_player(es["open_local_seed0"]), load_player(es["open_shared_seed0"])
    with pytest.raises(
        UserError,
        match=r"open_local_seed0 was trained on observations of size 508 \(local mode\), "
        r"but this world gives 808 \(shared mode\)",
    ):
        local.check_fits(shared.make_env())
    # a config.yaml that says another mode than the policy was trained in
    moved = copy_tree(theatre_sweep / "runs" / "open_local_seed0", tmp_path / "moved")
    cfg = yaml.safe_load((moved / "config.yaml").read_text())
    cfg["mode"] = "global"
    (moved / "config.yaml").write_text(yaml.safe_dump(cfg))
    with pytest.raises(UserError, match=r"holds a Local-MARL \(local\) policy, not ISM-Global \(global\)"):
        load_player(scan_path(moved)[0])
    corrupt = copy_tree(theatre_sweep / "runs" / "open_local_seed0", tmp_path / "corrupt")
    (corrupt / "policy.pt").write_bytes(b"\x00" * 100)
    with pytest.raises(UserError, match="is corrupt or not an ism-lab file"):
        load_player(scan_path(corrupt)[0])
    with pytest.raises(UserError, match="clever: no such folder"):
        player_for("clever/")
    with pytest.raises(UserError, match="holds 2 trained policies: name one run folder"):
        player_for(theatre_sweep)


def test_a_network_for_a_team_the_floor_lacks_is_refused_and_nothing_changes(theatre_sweep):
    es = entries(theatre_sweep)
    trained = load_player(es["open_shared_seed0"])
    lossy = trained.cfg.model_copy(update={"comm": trained.cfg.comm.model_copy(update={"offline": [3]})})
    shared = Player("lossy", lossy, net=trained.net)
    with pytest.raises(UserError, match="comm.offline names robot 3, but the team has 2 robots"):
        Arena([shared, load_player(es["greedy"])], n_robots=2)
    arena = Arena([shared, load_player(es["greedy"])])
    arena.run(3)
    before = arena.scoreboard()
    with pytest.raises(UserError, match="comm.offline names robot 3"):
        arena.set_team_size(3)
    assert arena.scoreboard() == before and [f.env.n_robots for f in arena.floors] == [4, 4]
    arena.set_team_size(5)
    a, b = arena.snapshots()
    assert len(a["robots"]) == 5 and np.array_equal(a["robots"], b["robots"])  # a new team, alike


def test_export_writes_the_table_as_json_and_markdown(tmp_path, theatre_sweep):
    es = entries(theatre_sweep)
    arena = Arena([load_player(es["open_shared_seed0"]), load_player(es["greedy"])], seed=2)
    arena.run(2 * EPISODE + 5)
    json_path, md_path = arena.export(tmp_path / "exports")
    data = json.loads(json_path.read_text())
    assert data["format"] == "ism-lab-arena/1" and data["decisions"] == 2 * EPISODE + 5
    assert data["results"] == arena.results() and data["summary"] == arena.summary()
    assert [f["floor"] for f in data["floors"]] == ["open_shared_seed0", "greedy"]
    assert data["world"]["episode_length"] == EPISODE and data["layout"] == "open"
    md = md_path.read_text()
    s = arena.summary()[1]
    assert f"| greedy | 2 | {s['avg_reward']:.2f} [{s['avg_reward_low']:.2f}, {s['avg_reward_high']:.2f}] |" in md
    assert md.count("\n| greedy | ") == 5  # the setup, the summary, so far, and its two episodes
    # the summary says how many episodes it holds (it said "from 2 episodes" for any number)
    assert f"finished episodes ({len(data['results'])} in all)" in md and len(data["results"]) == 4
    assert "Team score: the reward summed over the team" in md and f"{EPISODE} decisions each" in md
    assert "trained with" not in md  # the policies' own team: nothing to say
    # another team than the policies trained with is said, in the export as on the scoreboard
    arena.set_team_size(6)
    md = arena.export(tmp_path / "six")[1].read_text()
    assert "Every floor plays 6 robots; open_shared_seed0 trained with 4" in md
    assert sorted(p.name for p in (tmp_path / "exports").iterdir()) == ["arena.json", "arena.md"]
    before = fingerprint(theatre_sweep)
    with pytest.raises(UserError, match="nothing is written into a watched folder"):
        arena.export(theatre_sweep / "exports", watched=[theatre_sweep])
    assert fingerprint(theatre_sweep) == before


def test_a_players_generator_is_its_own():
    """MultiCategorical.sample(generator=...) draws from that generator only, and without
    one it draws from the global generator exactly as before."""
    from ism_lab.rl.networks import MultiCategorical

    dist = MultiCategorical([3, 3, 3, 2])
    logits = torch.randn(64, 11)
    torch.manual_seed(5)
    plain = dist.sample(logits)
    torch.manual_seed(5)
    assert torch.equal(dist.sample(logits, generator=None), plain)  # existing callers' numbers
    state = torch.get_rng_state()
    mine = dist.sample(logits, generator=torch.Generator().manual_seed(5))
    assert torch.equal(mine, plain) and torch.equal(torch.get_rng_state(), state)  # the global one untouched
