"""The colours (RGB) of the world's things, one set for every picture the lab draws: the
dashboard's 3D scene and its ISM heatmaps (`dashboard/scene.py`, `dashboard/ism_panel.py`)
and the pictures of `drawing/frames.py` (the envs' render, the theatre's GIFs and
videos), so that a robot, a package or a trash item looks the same in the browser and
in an exported video. Each medium keeps
only what is its own (the dashboard's offline robots, the pictures' text and background).
"""

ROBOT = (35, 85, 220)  # the paper's blue cubes
FROZEN = (165, 165, 175)  # a robot frozen after hitting trash or being shot
HEADING = (255, 255, 255)  # the stripe that shows where a robot faces
PACKAGE = (235, 170, 30)
TRASH = (215, 35, 35)
LASER = (240, 40, 200)
WALL = (70, 75, 85)
FLOOR = (228, 228, 232)
# a changing layout's door (layouts/changes.py): closed, a wall in wood brown, so that a
# door reads apart from the walls that never open; open, a faint line of the same hue
# that nothing collides with (the pictures blend it with the floor, the 3D scene makes
# it translucent)
DOOR = (150, 95, 45)
DOOR_OPEN = (190, 168, 152)  # DOOR 45 % over FLOOR

# the ISM's three layers, drawn in the colour of what they count
LAYER_COLOURS = {"robots": ROBOT, "packages": PACKAGE, "trash": TRASH}
