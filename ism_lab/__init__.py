"""ISM Lab: information sharing for cooperative multi-robot reinforcement learning.

Layers, one direction: config / layouts / files -> world (pymunk physics) -> ism (sensing,
the matrix, the hub) -> env (batch, PettingZoo) -> learning (policies, rl) -> sweep ->
report -> dashboard -> bench -> cli / commands. docs/ARCHITECTURE.md has the map; tests/test_layers.py checks it.
"""

__version__ = "0.1.0"
