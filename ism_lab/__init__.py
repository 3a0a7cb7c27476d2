"""ISM Lab: information sharing for cooperative multi-robot reinforcement learning.

Layers, one direction: config / layouts -> world (pymunk physics) -> sensing / ISM -> env
(batch, PettingZoo) -> learning (rl, runs, evaluate) -> sweep / report -> dashboard ->
bench -> cli / commands. docs/ARCHITECTURE.md has the map; tests/test_layers.py checks it.
"""

__version__ = "0.1.0"
