"""Draws a world snapshot (SPEC section 9) into the viser scene.

Every kind of object is ONE batched-mesh node whose instances are the objects, so a
frame is a handful of array assignments inside `server.atomic()` (the browser applies
them together) instead of hundreds of per-object messages. viser drops assignments of
unchanged arrays, so walls, parked items and the overlay cost nothing between changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser

from ism_lab.dashboard import meshes
from ism_lab.drawing.doors import doors_of, without_closed_doors
from ism_lab.drawing.palette import DOOR, FLOOR, FROZEN, HEADING, LASER, LAYER_COLOURS, PACKAGE, ROBOT, TRASH, WALL

# The world's colours are the lab's one palette (drawing/palette.py). A robot the network
# marks offline (its radio off: it uploads nothing, gets no matrix) is drawn near-black,
# over frozen grey, with a grey sensing square: it still sees, but shares nothing. The
# sensing square is a thin frame in the robots' blue.
OFFLINE = (25, 25, 30)
OFFLINE_SENSING = (140, 140, 150)
SENSING = ROBOT
WALL_HEIGHT = 3.0
# A changing layout's door (drawing/doors.py): closed, a box in the door's colour set a
# little into the wall (thinner and lower, so that no face of it meets a wall's face and
# flickers); open, a translucent strip on the floor along its segment.
CLOSED_DOOR = (0.85, 0.9)  # its width and height, as parts of the wall's
OPEN_DOOR_HEIGHT = 0.1
OPEN_DOOR_OPACITY = 0.45


@dataclass(frozen=True)
class Geometry:
    """Sizes from the world config, so the picture matches the physics."""

    floor: float = 100.0
    robot_size: float = 2.0
    item_radius: float = 0.75
    sensing: float = 20.0
    laser_length: float = 25.0
    laser_radius: float = 1.0
    grid: int = 10

    @classmethod
    def from_config(cls, world, ism) -> "Geometry":
        return cls(
            floor=world.floor,
            robot_size=world.robot_size,
            item_radius=world.item_radius,
            sensing=world.sensing.size,
            laser_length=world.laser.length,
            laser_radius=world.laser.radius,
            grid=ism.grid,
        )


class _Batch:
    """One batched-mesh node: its instances are all objects of one kind."""

    def __init__(self, scene: viser.SceneApi, name: str, mesh, color, **kwargs) -> None:
        v, f = mesh
        self.handle = scene.add_batched_meshes_simple(
            name,
            v,
            f,
            batched_wxyzs=np.zeros((0, 4), np.float32),
            batched_positions=np.zeros((0, 3), np.float32),
            batched_colors=color,
            **kwargs,
        )
        self.count = 0

    def set(self, **arrays: np.ndarray) -> None:
        """Assign per-instance arrays (the caller holds `server.atomic()`, so a change
        of instance count lands in one piece). viser sends only arrays that differ
        from what the browser has, so parked items and walls cost nothing per frame."""
        for name in ("batched_positions", "batched_wxyzs", "batched_scales", "batched_colors", "batched_opacities"):
            if name in arrays:
                setattr(self.handle, name, arrays[name])
        self.count = len(arrays.get("batched_positions", np.zeros((self.count, 3))))
        visible = self.count > 0
        if self.handle.visible != visible:
            self.handle.visible = visible


def setup_scene(server: viser.ViserServer, geom: Geometry) -> None:
    """What every floor shares, set once: +z up, the camera's start over one floor, and
    the lights."""
    scene = server.scene
    scene.set_up_direction("+z")
    set_camera(server, span=(geom.floor, geom.floor), centre=(0.0, 0.0), clients=False)
    # Plain lights, no environment map and no shadows: true colours from above, and
    # far less work for a browser without a GPU (software WebGL).
    scene.configure_environment_map(None)
    scene.configure_default_lights(enabled=False, cast_shadow=False)
    scene.add_light_ambient("/light/ambient", intensity=1.1)
    scene.add_light_directional("/light/sun", intensity=1.6, cast_shadow=False, wxyz=(0.97, 0.17, -0.17, 0.0))


def camera_height(span: tuple[float, float], aspect: float = 0.75) -> float:
    """Top-down over a (width, depth) area: high enough that a 75-degree (vertical) view
    holds it all in a canvas `aspect` as wide as tall (default 3/4: a browser not seen
    yet, with the two side panels docked)."""
    t = np.tan(np.radians(37.5))
    return float(max(span[1] * 0.5 / t, span[0] * 0.5 / (t * max(aspect, 0.2))) * 1.06)


def set_camera(
    server: viser.ViserServer, span: tuple[float, float], centre: tuple[float, float], clients: bool = True
) -> None:
    """Look straight down on `centre` from high enough to see `span`: for browsers that
    connect later (the initial camera) and, with `clients`, for the ones already there."""
    look_at = (float(centre[0]), float(centre[1]), 0.0)
    server.initial_camera.position = (look_at[0], look_at[1], camera_height(span))
    server.initial_camera.look_at = look_at
    server.initial_camera.up = (0.0, 1.0, 0.0)
    if not clients:
        return
    for client in server.get_clients().values():
        try:
            position = (look_at[0], look_at[1], camera_height(span, client.camera.aspect))
            with client.atomic():
                client.camera.up_direction = (0.0, 1.0, 0.0)
                client.camera.position = position
                client.camera.look_at = look_at
        except Exception:  # noqa: BLE001 - a browser that just left
            pass


class FloorView:
    """One floor and everything on it, under the scene node `prefix` placed at `offset`
    (x, y): the live world's floor, or one of the arena's."""

    def __init__(
        self, server: viser.ViserServer, geom: Geometry, prefix: str = "/live", offset: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        self.server = server
        self.geom = geom
        self.prefix = prefix
        scene = server.scene
        self.frames = 0  # scene updates sent, for the status line and the benchmarks
        # The parent node: moving or hiding it moves or hides the whole floor.
        self.root = scene.add_frame(prefix, position=(float(offset[0]), float(offset[1]), 0.0), show_axes=False)
        scene.add_box(
            f"{prefix}/floor",
            color=FLOOR,
            dimensions=(geom.floor, geom.floor, 0.2),
            position=(0.0, 0.0, -0.1),
            cast_shadow=False,
            receive_shadow=False,
        )
        box, flat = meshes.unit_box(), dict(cast_shadow=False, receive_shadow=False)
        self.walls = _Batch(scene, f"{prefix}/walls", box, WALL, **flat)
        self.doors = _Batch(scene, f"{prefix}/doors", box, DOOR, **flat)
        self.open_doors = _Batch(scene, f"{prefix}/open_doors", box, DOOR, opacity=OPEN_DOOR_OPACITY, **flat)
        self.overlay = _Batch(
            scene, f"{prefix}/ism_overlay", meshes.flat_tile(), (255, 255, 255), opacity=1.0, side="double", **flat
        )
        border = 0.25 / geom.sensing  # a quarter unit wide, whatever the square's size
        self.sensing = _Batch(
            scene, f"{prefix}/sensing", meshes.square_frame(border), SENSING, opacity=0.55, side="double", **flat
        )
        self.robots = _Batch(scene, f"{prefix}/robots", box, ROBOT, **flat)
        self.heading = _Batch(scene, f"{prefix}/heading", box, HEADING, **flat)
        self.packages = _Batch(scene, f"{prefix}/packages", meshes.cylinder(), PACKAGE, **flat)
        self.trash = _Batch(scene, f"{prefix}/trash", meshes.octahedron_sphere(), TRASH, flat_shading=True, **flat)
        self.lasers = _Batch(scene, f"{prefix}/lasers", box, LASER, opacity=0.6, **flat)
        self._wall_key: bytes | None = None

    @property
    def visible(self) -> bool:
        return bool(self.root.visible)

    @visible.setter
    def visible(self, on: bool) -> None:
        if self.root.visible != bool(on):
            self.root.visible = bool(on)

    def remove(self) -> None:
        self.root.remove()  # its children go with it

    # -- walls and doors only change with the layout ------------------------------
    def _walls_arrays(
        self, walls: np.ndarray, thickness: float, height: float = WALL_HEIGHT, extend: float | None = None
    ) -> dict[str, np.ndarray]:
        """Boxes along segments (K, 2, 2): `thickness` wide, `height` tall, on the floor,
        `extend` longer than the segment (default: the thickness, so that walls meeting
        at a corner close it)."""
        walls = np.asarray(walls, np.float64).reshape(-1, 2, 2)
        a, b = walls[:, 0], walls[:, 1]
        d = b - a
        length = np.hypot(d[:, 0], d[:, 1])
        mid = (a + b) / 2
        n = len(walls)
        pos = np.column_stack([mid, np.full(n, height / 2)]).astype(np.float32)
        extra = thickness if extend is None else extend
        scales = np.column_stack([length + extra, np.full(n, thickness), np.full(n, height)])
        return dict(
            batched_positions=pos,
            batched_wxyzs=meshes.yaw_quaternions(np.arctan2(d[:, 1], d[:, 0])),
            batched_scales=scales.astype(np.float32),
        )

    def _draw_layout(self, snap: dict, thickness: float) -> None:
        """The walls and doors of `snap`, sent only when they differ from those drawn (a
        door that opened, a wall that moved, another layout): between changes a frame
        sends nothing of them."""
        walls = np.asarray(snap["walls"], np.float64)
        doors, closed = doors_of(snap)
        key = b"|".join((walls.tobytes(), np.float64(thickness).tobytes(), doors.tobytes(), closed.tobytes()))
        if key == self._wall_key:
            return
        self.walls.set(**self._walls_arrays(without_closed_doors(walls, doors, closed), thickness))
        w, h = CLOSED_DOOR
        self.doors.set(**self._walls_arrays(doors[closed], thickness * w, WALL_HEIGHT * h, extend=thickness))
        self.open_doors.set(**self._walls_arrays(doors[~closed], thickness, OPEN_DOOR_HEIGHT, extend=0.0))
        self._wall_key = key

    # -- one frame -----------------------------------------------------------------
    def draw(
        self,
        snap: dict,
        thickness: float,
        overlay: np.ndarray | None = None,
        overlay_layer: str = "packages",
        offline: np.ndarray | None = None,
    ) -> None:
        """Send one frame. `overlay` is a (grid, grid) array of ISM counts to lay on the
        floor, or None to hide it; `offline` (n,) bool marks the robots that are offline."""
        g = self.geom
        robots = np.asarray(snap["robots"], np.float64).reshape(-1, 2)
        headings = np.asarray(snap["headings"], np.float64).reshape(-1)
        frozen = np.asarray(snap["frozen"], bool).reshape(-1)
        lasers = np.asarray(snap["lasers"], bool).reshape(-1)
        n = len(robots)
        q = meshes.yaw_quaternions(headings)
        fwd = np.column_stack([np.cos(headings), np.sin(headings)])
        s = g.robot_size

        with self.server.atomic():
            self._draw_layout(snap, thickness)

            off = np.zeros(n, bool) if offline is None or len(offline) != n else np.asarray(offline, bool)
            colors = np.where(frozen[:, None], np.array(FROZEN, np.uint8), np.array(ROBOT, np.uint8))
            colors = np.where(off[:, None], np.array(OFFLINE, np.uint8), colors).astype(np.uint8)
            self.robots.set(
                batched_positions=_xyz(robots, s / 2),
                batched_wxyzs=q,
                batched_scales=np.full((n, 3), s, np.float32),
                batched_colors=colors,
            )
            # A white stripe on the roof from the centre to the front: the heading.
            self.heading.set(
                batched_positions=_xyz(robots + fwd * s / 4, s + 0.1),
                batched_wxyzs=q,
                batched_scales=np.tile(np.array([s / 2, s / 4, 0.2], np.float32), (n, 1)),
            )
            frame = np.where(off[:, None], np.array(OFFLINE_SENSING, np.uint8), np.array(SENSING, np.uint8))
            self.sensing.set(
                batched_positions=_xyz(robots, 0.06),
                batched_wxyzs=q,
                batched_scales=np.full((n, 3), g.sensing, np.float32),
                batched_colors=frame.astype(np.uint8),
            )

            r = g.item_radius
            packages = np.asarray(snap["packages"], np.float64).reshape(-1, 2)
            trash = np.asarray(snap["trash"], np.float64).reshape(-1, 2)
            self.packages.set(
                batched_positions=_xyz(packages, r / 2),
                batched_wxyzs=_ident(len(packages)),
                batched_scales=np.tile(np.array([r, r, r], np.float32), (len(packages), 1)),
            )
            self.trash.set(
                batched_positions=_xyz(trash, r),
                batched_wxyzs=_ident(len(trash)),
                batched_scales=np.full((len(trash), 3), r, np.float32),
            )

            # Beams from the robot's front to the first thing they hit (`laser_lengths`
            # when the snapshot has it, else the full range); a frozen robot cannot fire.
            lengths = np.asarray(snap.get("laser_lengths", np.full(n, g.laser_length)), np.float64).reshape(-1)
            firing = lasers & ~frozen & (lengths > 0.05)
            L = lengths[firing]
            start = robots[firing] + fwd[firing] * s / 2
            scales = np.column_stack([L, np.full(len(L), g.laser_radius), np.full(len(L), 0.3)])
            self.lasers.set(
                batched_positions=_xyz(start + fwd[firing] * L[:, None] / 2, s / 2),
                batched_wxyzs=q[firing],
                batched_scales=scales.astype(np.float32),
            )
            self._draw_overlay(overlay, overlay_layer)
        self.frames += 1

    def _draw_overlay(self, counts: np.ndarray | None, layer: str) -> None:
        if counts is None:
            self.overlay.set(batched_positions=np.zeros((0, 3), np.float32), batched_wxyzs=np.zeros((0, 4), np.float32))
            return
        d = counts.shape[0]
        cell = self.geom.floor / d
        centres = -self.geom.floor / 2 + (np.arange(d) + 0.5) * cell
        # row = x cell, column = y cell (SPEC section 6), so index [i, j] sits at (x_i, y_j)
        xs, ys = np.meshgrid(centres, centres, indexing="ij")
        pos = np.column_stack([xs.ravel(), ys.ravel(), np.full(d * d, 0.03)]).astype(np.float32)
        level = counts.ravel() / max(float(counts.max()), 1.0)
        base = np.array(LAYER_COLOURS.get(layer, PACKAGE), np.float64)
        colors = (255 - (255 - base)[None, :] * level[:, None]).astype(np.uint8)
        # Empty cells stay faintly visible so the grid itself reads on the floor.
        opacities = (0.12 + 0.6 * level).astype(np.float32)
        self.overlay.set(
            batched_positions=pos,
            batched_wxyzs=_ident(d * d),
            batched_scales=np.tile(np.array([cell * 0.94, cell * 0.94, 1.0], np.float32), (d * d, 1)),
            batched_colors=colors,
            batched_opacities=opacities,
        )


def _xyz(xy: np.ndarray, z: float) -> np.ndarray:
    return np.column_stack([xy, np.full(len(xy), z)]).astype(np.float32)


def _ident(n: int) -> np.ndarray:
    q = np.zeros((n, 4), np.float32)
    q[:, 0] = 1.0
    return q


class SceneView(FloorView):
    """The live world's floor, with the scene's camera and lights (set once)."""

    def __init__(self, server: viser.ViserServer, geom: Geometry) -> None:
        setup_scene(server, geom)
        super().__init__(server, geom, prefix="/live")
