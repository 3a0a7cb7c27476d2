"""The worlds of a batch share one pymunk space and never meet: at the largest floor a
config allows, every robot of every world drives out to its own walls and stops there."""

import numpy as np
import pytest

from ism_lab.config import WorldConfig
from ism_lab.layouts import LayoutFile, load_layout
from ism_lab.world import BatchWorld, editing


def _largest(model, name: str) -> float:
    """The upper bound a config model puts on one of its fields."""
    return next(c.le for c in model.model_fields[name].metadata if hasattr(c, "le"))


FLOOR = _largest(WorldConfig, "floor")
THICKEST = _largest(LayoutFile, "thickness")
WORLDS = 9  # a 3 x 3 grid of worlds: the middle one has a neighbour on every side
# robot i starts just off the centre heading out east, north, west, south
OUTWARD = [((3.0, 0.0), 0.0), ((0.0, 3.0), np.pi / 2), ((-3.0, 0.0), np.pi), ((0.0, -3.0), -np.pi / 2)]
FORWARD = np.array([1, 0, 0, 0])


def _outer_walls_only(tmp_path, thickness: float):
    path = tmp_path / "outer.yaml"
    path.write_text(f"name: outer\nthickness: {thickness}\nwalls: []\n")
    return load_layout(path, FLOOR)


@pytest.mark.parametrize("thickness", [1.0, THICKEST])
def test_at_the_largest_floor_every_robot_of_a_batch_stops_at_its_own_walls(tmp_path, thickness):
    """The walls are swapped in live, as the dashboard does: the worlds move apart for them."""
    cfg = WorldConfig(floor=FLOOR, n_robots=len(OUTWARD), n_packages=0, n_trash=0)
    world = BatchWorld(cfg, load_layout("open", FLOOR), WORLDS, len(OUTWARD), seed=0)
    world.set_layout(_outer_walls_only(tmp_path, thickness))
    for e in range(WORLDS):
        for i, (xy, heading) in enumerate(OUTWARD):
            editing.place_robot(world, e, i, xy, heading)
    actions = np.broadcast_to(FORWARD, (WORLDS, len(OUTWARD), 4))
    for _ in range(int(FLOOR / 2 / cfg.top_speed / cfg.decision_dt) + 20):  # to the wall at top speed, and more
        world.step(actions)

    p = world.pos
    out = np.stack([p[:, 0, 0], p[:, 1, 1], -p[:, 2, 0], -p[:, 3, 1]], axis=1)  # (world, robot)
    aside = np.stack([p[:, 0, 1], p[:, 1, 0], p[:, 2, 1], p[:, 3, 0]], axis=1)
    stop = FLOOR / 2 - thickness / 2 - cfg.robot_size / 2  # its front face on the wall's inner surface
    assert np.all((out > stop - 0.05) & (out <= stop + 0.03)), (
        f"robots should stop {stop:g} out from the centre of their world; they stopped at\n{np.round(out, 2)}"
    )
    assert np.all(np.abs(aside) < 0.01) and np.all(np.abs(world.vel) < 0.5)
