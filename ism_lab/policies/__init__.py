"""Scripted baselines on the robots' action space: the yardstick for learning."""

from ism_lab.policies.scripted import GreedyPolicy, RandomPolicy, make_scripted

__all__ = ["GreedyPolicy", "RandomPolicy", "make_scripted"]
