"""Issue 30, point 3: a changing layout drawn as it is at each decision, in the pictures
(`render()`, `ism-lab render`, the arena's films), in recordings and their replays, and
in the dashboard's 3D scene (its walls follow the snapshot's)."""

import imageio.v3 as iio
import numpy as np

from ism_lab.cli import main
from ism_lab.config import load_experiment
from ism_lab.drawing.frames import FloorScene, Painter
from ism_lab.drawing.palette import FLOOR, WALL
from ism_lab.env import BatchEnv
from ism_lab.theatre.recording import Recorder, load_recording

DOOR = np.array([-17.0, 5.0])  # the middle of office_doors' north-west door: closed over decisions 250..499


def office_doors(n_robots=4, **overrides):
    cfg = load_experiment("static_configs/experiments/default.yaml", overrides=overrides)
    return BatchEnv(cfg.world, cfg.ism, layout="office_doors", mode="shared", n_envs=1, n_robots=n_robots, seed=0)


def until(env, clock):
    rng = np.random.default_rng(0)
    while env.clock < clock:
        env.step(rng.integers(0, env.action_nvec, size=(1, env.n_robots, 4)))


def colour_at(painter, picture, xy, k=0):
    px = painter._to_px(k, np.asarray(xy, float))
    ox, oy = painter.origins[k]
    return tuple(int(c) for c in picture[int(oy + px[1]), int(ox + px[0])])


def test_the_picture_shows_the_door_while_it_is_closed():
    env = office_doors(n_robots=1, **{"world.n_packages": 0, "world.n_trash": 0})
    env.reset()
    env.place_robot(0, 0, (30.0, -30.0))
    painter = Painter([FloorScene.of_env(env, "office_doors")])
    assert colour_at(painter, painter.paint([env.snapshot()]), DOOR) == FLOOR
    until(env, 260)
    env.place_robot(0, 0, (30.0, -30.0))
    assert colour_at(painter, painter.paint([env.snapshot()]), DOOR) == WALL
    until(env, 510)
    env.place_robot(0, 0, (30.0, -30.0))
    assert colour_at(painter, painter.paint([env.snapshot()]), DOOR) == FLOOR


def test_a_recording_keeps_the_walls_of_every_decision(tmp_path):
    env = office_doors()
    env.reset()
    until(env, 240)
    rec = Recorder("office_doors")
    rng = np.random.default_rng(1)
    rec.add(env, 0)
    for _ in range(20):  # across the door closing at 250
        _, reward, _, _ = env.step(rng.integers(0, env.action_nvec, size=(1, 4, 4)))
        rec.add(env, 0, reward[0])
    path = rec.save(tmp_path / "doors.npz")
    back = load_recording(path)
    assert len(back.frame(0)["walls"]) == 11 and len(back.frame(20)["walls"]) == 12
    assert np.array_equal(back.frame(20)["walls"], env.snapshot()["walls"])
    assert back.floors[0]["layout"] == "office_doors"
    video = tmp_path / "doors.gif"
    assert main(["render", "--recording", str(path), "--out", str(video)]) == 0
    frames = iio.imread(video, index=None)
    painter = Painter([FloorScene.of_env(env, "office_doors")])
    # the GIF's picture is the painter's: the door is floor in the first frame, wall in the last
    assert colour_at(painter, frames[0], DOOR) == FLOOR
    assert colour_at(painter, frames[-1], DOOR) == WALL


def test_ism_lab_render_plays_the_changing_layout(tmp_path):
    video = tmp_path / "greedy.gif"
    assert (
        main(["render", "--run", "greedy", "--layout", "office_doors", "--decisions", "260", "--out", str(video)]) == 0
    )
    frames = iio.imread(video, index=None)
    env = office_doors()
    painter = Painter([FloorScene.of_env(env, "greedy")])
    assert colour_at(painter, frames[0], DOOR) == FLOOR and colour_at(painter, frames[-1], DOOR) == WALL


def test_the_dashboard_scene_redraws_the_walls_it_is_given():
    import viser

    from ism_lab.dashboard.scene import FloorView, Geometry

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        env = office_doors()
        env.reset()
        view = FloorView(server, Geometry())
        view.draw(env.snapshot(), 1.0)
        assert view.walls.count == 11
        until(env, 251)
        view.draw(env.snapshot(), 1.0)
        assert view.walls.count == 12  # the door's leaf, in the browser's scene
        door = view.walls.handle.batched_positions[-1]
        assert np.allclose(door[:2], DOOR)
    finally:
        server.stop()
