"""`ism-lab bench decision`: the figures docs/RESULTS.md quotes for what a decision costs
a robot. The multiply-adds are those of the layers the robot runs: checked against the
layer sizes by hand for the MLP encoder, and MAPPO's map-reading critic costs a robot
nothing."""

import json

from ism_lab.cli import main


def rows(capsys, *args) -> dict:
    assert main(["bench", "decision", "--json", "--envs", "2", "--decisions", "3", *args]) == 0
    return {r["mode"]: r for r in map(json.loads, capsys.readouterr().out.splitlines())}


def test_the_acting_network_is_counted_layer_by_layer(capsys):
    out = rows(
        capsys,
        "--set",
        "ppo.encoder=mlp",
        "--set",
        "ppo.hidden_units=64",
        "--set",
        "ppo.num_layers=2",
        "--modes",
        "local",
        "mappo",
        "shared",
        "commnet",
    )
    local = out["local"]
    # 508 inputs -> 64 -> 64 -> 11 logits (three branches of 3 and one of 2); no value head
    assert local["obs_dim"] == 508
    assert local["actor_multiply_adds_per_robot"] == 508 * 64 + 64 * 64 + 64 * 11
    assert local["actor_params"] == (508 * 64 + 64) + (64 * 64 + 64) + (64 * 11 + 11)
    # MAPPO acts as Local does: its critic, which reads the map, is training's alone
    assert out["mappo"]["actor_multiply_adds_per_robot"] == local["actor_multiply_adds_per_robot"]
    assert out["shared"]["actor_multiply_adds_per_robot"] > local["actor_multiply_adds_per_robot"]
    assert out["commnet"]["actor_multiply_adds_per_robot"] > local["actor_multiply_adds_per_robot"]
    # the radio: nothing for Local and MAPPO, the matrix down for ISM-Shared, a message each way for CommNet
    assert (local["upload_bytes_per_robot"], local["broadcast_bytes_per_robot"]) == (0, 0)
    assert (out["mappo"]["upload_bytes_per_robot"], out["mappo"]["broadcast_bytes_per_robot"]) == (0, 0)
    shared = out["shared"]
    assert shared["broadcast_bytes_per_robot"] == 3 * 10 * 10 * 2
    # 16 bytes of pose and counts, 10 per item it observes (both figures rounded when printed)
    assert abs(shared["upload_bytes_per_robot"] - (16 + 10 * shared["items_seen_per_robot"])) < 0.1
    assert (out["commnet"]["upload_bytes_per_robot"], out["commnet"]["broadcast_bytes_per_robot"]) == (64, 64)
    assert all(r["actor_us_per_robot"] > 0 for r in out.values())


def test_bad_flags_are_refused(capsys):
    assert main(["bench", "decision", "--envs", "0"]) == 2
    assert "--envs must be at least 1" in capsys.readouterr().err
