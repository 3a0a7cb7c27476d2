"""Paper Eq. 1: the per-robot reward of one decision.

    R = +2   for each package the robot collects (touches)
        +0.2 for each trash its laser cleans
        -2   for each decision its laser hits another robot
        -2   for each trash it touches
(the values come from `RewardConfig`; SPEC section 4).
"""

from __future__ import annotations

import numpy as np

from ism_lab.config import RewardConfig


def eq1_reward(
    r: RewardConfig, packages: np.ndarray, trash_cleaned: np.ndarray, robots_shot: np.ndarray, trash_touched: np.ndarray
) -> np.ndarray:
    """Event counts per robot (E, N) in, reward per robot (E, N) out."""
    return (
        r.package * packages
        + r.trash_cleaned * trash_cleaned
        + r.robot_shot * robots_shot
        + r.trash_touched * trash_touched
    ).astype(np.float32)
