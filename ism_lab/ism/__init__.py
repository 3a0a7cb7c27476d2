"""Sensing and the Information Sharing Matrix: the layer between the world and the env.

    sensing.py  what one robot senses: its egocentric square, the local grid, walls that
                block the view (SPEC sections 5-6)
    matrix.py   the ISM: paper Eq. 2 (`ism_cell`), ISM-Global, and Algorithm 1
                (`ism_shared`, ISM-Shared)
    hub.py      ISM-Shared over a lossy network (config `comm`): dropped and late
                uploads, silent robots, lost broadcasts, forgetting

The matrix's public names are importable from here: `from ism_lab.ism import ism_shared`.
"""

from ism_lab.ism.matrix import (
    LAYER_NAMES,  # noqa: F401
    count_layers,  # noqa: F401
    ism_cell,  # noqa: F401
    ism_global,  # noqa: F401
    ism_shared,  # noqa: F401
    shared_item_masks,  # noqa: F401
)
