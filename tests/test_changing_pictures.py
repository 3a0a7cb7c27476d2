"""Issue 30, point 3: a changing layout drawn as it is at each decision, in the pictures
(`render()`, `ism-lab render`, the arena's films), in recordings and their replays, and
in the dashboard's 3D scene (its walls follow the snapshot's). A door is drawn as a
door: closed, in its own colour instead of the walls'; open, as a faint dashed line
that the physics does not see."""

import imageio.v3 as iio
import numpy as np

from ism_lab.cli import main
from ism_lab.config import load_experiment
from ism_lab.drawing.frames import FloorScene, Painter
from ism_lab.drawing.palette import DOOR as DOOR_COLOUR
from ism_lab.drawing.palette import DOOR_OPEN, FLOOR, WALL
from ism_lab.env import BatchEnv
from ism_lab.theatre.recording import Recorder, load_recording

DOOR = np.array([-17.0, 5.0])  # the middle of office_doors' north-west door: closed over decisions 250..499
DOOR_ENDS = np.array([[-22.0, 5.0], [-12.0, 5.0]])  # its leaf, wall 7
SHUT = (DOOR_COLOUR,)  # what the door's middle may show while it is closed
OPEN = (FLOOR, DOOR_OPEN)  # ... and while it is open: the dashed line, or a gap between its dashes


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


def colours_along(painter, picture, a, b, k=0, n=200):
    """The colours of the picture's pixels along the world segment a-b."""
    return {colour_at(painter, picture, a + (b - a) * t, k) for t in np.linspace(0, 1, n)}


def empty_office_doors():
    """office_doors with nothing on the floor near the doors: one robot far away, no items."""
    env = office_doors(n_robots=1, **{"world.n_packages": 0, "world.n_trash": 0})
    env.reset()
    env.place_robot(0, 0, (30.0, -30.0))
    return env


def test_the_picture_shows_the_door_open_and_closed():
    env = empty_office_doors()
    painter = Painter([FloorScene.of_env(env, "office_doors")])
    assert colour_at(painter, painter.paint([env.snapshot()]), DOOR) in OPEN
    until(env, 260)
    env.place_robot(0, 0, (30.0, -30.0))
    assert colour_at(painter, painter.paint([env.snapshot()]), DOOR) in SHUT
    until(env, 510)
    env.place_robot(0, 0, (30.0, -30.0))
    assert colour_at(painter, painter.paint([env.snapshot()]), DOOR) in OPEN


def test_a_door_is_drawn_apart_from_the_walls_and_the_floor_in_both_states():
    env = empty_office_doors()
    # the door's centre line, short of the walls beside it (which cover its ends)
    a, b = DOOR_ENDS[0] + [1.0, 0.0], DOOR_ENDS[1] - [1.0, 0.0]
    wall_a, wall_b = np.array([-45.0, 5.0]), np.array([-30.0, 5.0])  # wall 0, beside the door
    floor_a, floor_b = np.array([-45.0, 20.0]), np.array([-30.0, 20.0])  # a room's empty floor
    pictures = {}
    for clock, closed in ((0, False), (260, True)):
        until(env, clock)
        env.place_robot(0, 0, (30.0, -30.0))
        snap = env.snapshot()
        assert list(snap["doors_closed"]) == [closed, False]
        assert np.array_equal(snap["doors"], [DOOR_ENDS, [[15.0, -5.0], [25.0, -5.0]]])
        painter = Painter([FloorScene.of_env(env, "office_doors")])
        picture = painter.paint([snap])
        pictures[closed] = picture
        door = colours_along(painter, picture, a, b)
        wall = colours_along(painter, picture, wall_a, wall_b)
        floor = colours_along(painter, picture, floor_a, floor_b)
        assert wall == {WALL} and floor == {FLOOR}
        if closed:
            assert door == {DOOR_COLOUR}  # solid, in the door's colour
        else:
            assert door == {DOOR_OPEN, FLOOR}  # dashes, with the floor between them
        assert not door & wall and door - floor  # never the wall's colour, never bare floor
        # the other door (wall 8) is open at both clocks, and drawn so
        assert colours_along(painter, picture, np.array([16.0, -5.0]), np.array([24.0, -5.0])) == {DOOR_OPEN, FLOOR}
    # the physics sees the closed door only: the snapshot's walls are those that stand
    assert len(env.snapshot()["walls"]) == 12
    assert not np.array_equal(pictures[False], pictures[True])


def test_a_fixed_layout_has_no_doors():
    cfg = load_experiment("static_configs/experiments/default.yaml")
    env = BatchEnv(cfg.world, cfg.ism, layout="office", mode="shared", n_envs=1, n_robots=2, seed=0)
    env.reset()
    snap = env.snapshot()
    assert snap["doors"].shape == (0, 2, 2) and snap["doors_closed"].shape == (0,)
    painter = Painter([FloorScene.of_env(env, "office")])
    colours = {tuple(c) for c in painter.paint([snap]).reshape(-1, 3)}
    assert DOOR_COLOUR not in colours and DOOR_OPEN not in colours


def test_a_recording_keeps_the_walls_and_doors_of_every_decision(tmp_path):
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
    assert np.array_equal(back.frame(0)["doors"], env.snapshot()["doors"])
    assert list(back.frame(0)["doors_closed"]) == [False, False]
    assert list(back.frame(20)["doors_closed"]) == [True, False]
    assert back.floors[0]["layout"] == "office_doors"
    video = tmp_path / "doors.gif"
    assert main(["render", "--recording", str(path), "--out", str(video)]) == 0
    frames = iio.imread(video, index=None)
    painter = Painter([FloorScene.of_env(env, "office_doors")])
    # the GIF's picture is the painter's, the doors' colours kept exactly: open in the
    # first frame, closed in the last
    assert colour_at(painter, frames[0], DOOR) in OPEN
    assert colour_at(painter, frames[-1], DOOR) in SHUT
    a, b = DOOR_ENDS[0] + [1.0, 0.0], DOOR_ENDS[1] - [1.0, 0.0]
    assert DOOR_OPEN in colours_along(painter, frames[0], a, b)


def test_a_recording_made_before_doors_were_recorded_still_replays(tmp_path):
    env = office_doors()
    env.reset()
    until(env, 245)
    rec = Recorder("office_doors")
    rec.add(env, 0)
    until(env, 255)
    rec.add(env, 0)
    path = rec.save(tmp_path / "doors.npz")
    with np.load(path) as z:  # the file as an older ism-lab wrote it: walls, no doors
        arrays = {k: z[k] for k in z.files if not k.split("/")[-1].startswith("door")}
    assert "f0/wall_sets" in arrays and len(arrays) < len(np.load(path).files)
    old = tmp_path / "old.npz"
    np.savez_compressed(old, **arrays)
    back = load_recording(old)
    assert back.frame(1)["doors"].shape == (0, 2, 2)
    video = tmp_path / "old.gif"
    assert main(["render", "--recording", str(old), "--out", str(video)]) == 0
    frames = iio.imread(video, index=None)
    painter = Painter([FloorScene.of_env(env, "office_doors")])
    # without doors, a closed door is drawn as the wall it was, an open one not at all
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
    assert colour_at(painter, frames[0], DOOR) in OPEN and colour_at(painter, frames[-1], DOOR) in SHUT


def test_the_dashboard_scene_draws_the_doors_it_is_given():
    import viser

    from ism_lab.dashboard.scene import FloorView, Geometry

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        env = office_doors()
        env.reset()
        view = FloorView(server, Geometry())
        sent = {"walls": 0, "doors": 0, "open_doors": 0}
        for name in sent:  # count what reaches the browser's scene
            batch = getattr(view, name)
            batch.set = (lambda f, n: lambda **a: (sent.__setitem__(n, sent[n] + 1), f(**a)))(batch.set, name)

        def door_at(batch, xy):
            return any(np.allclose(p[:2], xy) for p in batch.handle.batched_positions[: batch.count])

        view.draw(env.snapshot(), 1.0)
        # both doors open: the walls that stand, and the doors as translucent strips
        assert view.walls.count == 11 and view.doors.count == 0 and view.open_doors.count == 2
        assert door_at(view.open_doors, DOOR) and door_at(view.open_doors, [20.0, -5.0])
        assert view.open_doors.handle.opacity < 1.0
        until(env, 251)
        view.draw(env.snapshot(), 1.0)
        # the north-west door closed: a door in the browser's scene, not one more wall
        assert view.walls.count == 11 and view.doors.count == 1 and view.open_doors.count == 1
        assert door_at(view.doors, DOOR) and not door_at(view.walls, DOOR)
        assert not np.array_equal(view.doors.handle.batched_colors, view.walls.handle.batched_colors)
        assert sent == {"walls": 2, "doors": 2, "open_doors": 2}
        for _ in range(3):  # while the walls and doors stay, nothing of them is sent again
            env.step(np.zeros((1, 4, 4), np.int64))
            view.draw(env.snapshot(), 1.0)
        assert sent == {"walls": 2, "doors": 2, "open_doors": 2}
        until(env, 501)
        view.draw(env.snapshot(), 1.0)
        assert view.doors.count == 0 and view.open_doors.count == 2 and sent["doors"] == 3
    finally:
        server.stop()
