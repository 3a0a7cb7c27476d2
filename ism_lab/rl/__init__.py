"""PPO with one actor-critic shared by all robots of a team (SPEC section 7).

`config` is a pure data model (imported by `ism_lab.config`, so it must not import torch);
`networks`, `rollout`, `normalise` and `ppo` hold the learning code.
"""
