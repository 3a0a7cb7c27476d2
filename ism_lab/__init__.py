"""ISM Lab: information sharing for cooperative multi-robot reinforcement learning.

Layers, one direction: world (pymunk physics) -> sensing / ISM -> env (batch, PettingZoo)
-> rl (PPO) -> dashboard / cli.
"""

__version__ = "0.1.0"
