"""The physics world: robots on pymunk, items, laser and rewards in numpy (all worlds at once)."""

from ism_lab.world.batch_world import BatchWorld, StepEvents

__all__ = ["BatchWorld", "StepEvents"]
