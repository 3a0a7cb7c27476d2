"""How a robot's velocity changes on one physics step: ML-Agents FoodCollector's
`MoveAgent`, which runs on every physics step with the decision's action (SPEC section 3).

    direction d = forward * heading + strafe * right       (they add up: a diagonal is faster)
    firing:  v *= laser_velocity_factor (0.75), push *= laser_move_factor (0.5)
    frozen:  no push; v *= frozen_velocity_factor (1: it coasts)
    if |v| > slowdown_speed (5):  v *= slowdown_factor (0.95)
    v' = (v + accel * d) * (1 - drag * dt)                  (accel 2, drag 0.5/s, dt 0.02 s)

The slow-down looks at the velocity before the push, as in Unity, where `AddForce(...,
VelocityChange)` only lands in the physics step that follows `MoveAgent`. Top speed
straight ahead is the fixed point v = 0.99 (0.95 v + 2) = 33.3 units/s.

pymunk moves a body with the velocity it has *before* its forces are integrated, and
solves contacts after that. So the part of v' that the robot already had goes in as the
body's velocity, and the push as a force, which a wall contact cancels in the same step
(a push set as velocity would carry the robot into the wall first).
"""

from __future__ import annotations

import numpy as np

from ism_lab.config import WorldConfig


class MoveAgent:
    """One decision's actions for every robot (E, N), applied step by step."""

    def __init__(
        self,
        cfg: WorldConfig,
        angle: np.ndarray,
        angvel: np.ndarray,
        forward: np.ndarray,
        strafe: np.ndarray,
        firing: np.ndarray,
        frozen: np.ndarray,
    ):
        self.cfg = cfg
        self.keep = max(0.0, 1.0 - cfg.drag * cfg.physics_dt)
        factor = np.where(firing, cfg.laser_velocity_factor, np.where(frozen, cfg.frozen_velocity_factor, 1.0))
        self.factor = factor[..., None]
        push = cfg.accel * np.where(firing, cfg.laser_move_factor, 1.0) * ~frozen * self.keep
        # the heading at the start of each physics step (the body turns at angvel)
        S = cfg.physics_steps_per_decision
        a = angle[None] + angvel[None] * (cfg.physics_dt * np.arange(S)[:, None, None])
        c, s = np.cos(a), np.sin(a)
        self.dv = np.empty(a.shape + (2,))
        self.dv[..., 0] = (forward * c + strafe * s) * push  # right of heading (c, s) is (s, -c)
        self.dv[..., 1] = (forward * s - strafe * c) * push

    def step(self, k: int, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Physics step k of the decision: (velocity the body moves with during the step,
        velocity change the push adds), both (E, N, 2), drag and the optional hard cap
        already applied."""
        cfg = self.cfg
        v = vel * self.factor
        if cfg.slowdown_factor < 1.0:
            fast = (v[..., 0] ** 2 + v[..., 1] ** 2) > cfg.slowdown_speed**2
            v[fast] *= cfg.slowdown_factor
        v *= self.keep
        if cfg.max_speed is not None:
            speed = np.sqrt(v[..., 0] ** 2 + v[..., 1] ** 2)[..., None]
            v *= np.minimum(1.0, cfg.max_speed / np.maximum(speed, 1e-12))
        return v, self.dv[k]
