"""What each method puts on the radio, in bytes per robot per decision (docs/BASELINES.md).

The encoding a real team would use for what the simulator passes around:

* a float is 4 bytes (float32), an ISM cell count 2 (uint16), an item's number 2 (uint16);
* ISM-Shared's upload (robot -> hub, `ism_lab/ism/hub.py`): the robot's pose (x, y,
  heading: 12 bytes), how many packages and how many trash items follow (2 + 2), and for
  each observed item its number and where it was seen (2 + 8): 16 + 10 k bytes for k items;
* the hub's broadcast (hub -> robot) in ISM-Global and ISM-Shared: the matrix, layers x
  d x d counts (3 x 10 x 10 x 2 = 600 bytes by default), to every robot;
* CommNet (`ism_lab/ism/relay.py`): each robot's message, message_size floats (16 x 4 = 64
  bytes by default), up to the hub; the hub relays to each robot the mean of its
  teammates' messages, the same size;
* Local and MAPPO send nothing while they act: MAPPO's critic reads ISM-Global only in
  training (a simulator's or a logger's job, not the robots').

`radio_bytes` gives both directions for a method; the headline figure of each method
(`headline`) is what issue 19 asks for: ISM-Shared's upload, CommNet's message,
ISM-Global's broadcast, 0 for Local and MAPPO. An offline robot sends and receives
nothing; `items_seen` is the mean number of items a robot observes per decision
(measured by `ism_lab.rl.evaluate.rollout_totals`; `expected_items_seen` is the
uniform-floor estimate).
"""

from __future__ import annotations

from ism_lab.methods import method

FLOAT, COUNT, ITEM_ID = 4, 2, 2
POSE = 3 * FLOAT
UPLOAD_HEADER = POSE + 2 * COUNT  # the pose and the two item counts
PER_ITEM = ITEM_ID + 2 * FLOAT  # an item's number and where it was seen


def expected_items_seen(world) -> float:
    """Items a robot's sensing square holds on average when items are spread uniformly
    over the floor (walls and the floor's edge ignored)."""
    return (world.n_packages + world.n_trash) * min(1.0, (world.sensing.size / world.floor) ** 2)


def radio_bytes(mode: str, ism, message_size: int, items_seen: float = 0.0) -> dict[str, float]:
    """{"upload": robot -> hub, "broadcast": hub -> robot}, bytes per robot per decision."""
    m = method(mode)
    matrix = len(ism.layers) * ism.grid**2 * COUNT
    if m.messages:
        return {"upload": message_size * FLOAT, "broadcast": message_size * FLOAT}
    if m.ism == "shared":
        return {"upload": UPLOAD_HEADER + PER_ITEM * items_seen, "broadcast": matrix}
    if m.ism == "global" and m.actor_reads_ism:
        return {"upload": 0.0, "broadcast": matrix}
    return {"upload": 0.0, "broadcast": 0.0}


def headline(mode: str, ism, message_size: int, items_seen: float = 0.0) -> float:
    """The one figure per method: what it sends (ISM-Global: what its hub broadcasts)."""
    b = radio_bytes(mode, ism, message_size, items_seen)
    return b["upload"] if b["upload"] else b["broadcast"]
