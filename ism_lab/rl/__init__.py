"""PPO with one actor-critic shared by all robots of a team (SPEC section 7).

`config` is a pure data model (imported by `ism_lab.config`, so it must not import torch);
`networks` (actor-critic, MultiDiscrete distribution), `rollout` (collection),
`normalise` (value normalisation), `ppo` (the trainer, read top to bottom) and `export`
(ONNX) hold the learning code. docs/ppo.md explains the choices and the measurements.
"""
