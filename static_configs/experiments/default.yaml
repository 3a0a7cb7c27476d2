# The default experiment: the paper's setup (SPEC sections 1-7), open warehouse,
# 4 robots, ISM-Shared. Every key can be overridden, e.g. --set world.n_packages=30.
name: default
layout: open
mode: shared
seed: 0
world: {}
ism: {}
ppo:
  # run length and bookkeeping, in agent steps (robot decisions summed over robots and worlds)
  max_steps: 2500000          # the paper's 2.5 million steps
  summary_freq: 10000         # one metrics row / TensorBoard point per 10k steps (ML-Agents)
  checkpoint_interval: 500000 # ML-Agents' default
  keep_checkpoints: 5
  # rollout: n_envs worlds x n_robots x time_horizon = buffer (40 x 4 x 64 = 10240)
  buffer_size: 10240
  time_horizon: 64
  n_envs: null                # null: round(buffer_size / (n_robots * time_horizon))
  # optimisation
  batch_size: 1024
  num_epoch: 3
  learning_rate: 3.0e-4
  learning_rate_schedule: linear
  beta: 5.0e-3                # entropy coefficient
  beta_schedule: linear
  epsilon: 0.2                # clip range
  epsilon_schedule: linear
  learning_rate_min: 1.0e-10  # floors of the linear decays, as ML-Agents' PPO optimiser
  beta_min: 1.0e-5
  epsilon_min: 0.1
  lambd: 0.95
  gamma: 0.99
  value_coef: 0.5
  clip_value_loss: true
  max_grad_norm: 0.5
  adam_eps: 1.0e-5
  normalize_advantage: true
  normalize_value: true
  # network: one actor-critic shared by every robot of the team
  encoder: cnn                # conv stacks over the local grid and the ISM (docs/ppo.md; chosen by the pilot in docs/RESULTS.md)
  cnn_channels: [8, 16]       # half of ML-Agents' widths: 1.9x the train speed of [16, 32] on CPU (docs/RESULTS.md)
  hidden_units: 128
  num_layers: 2
  shared_trunk: true
  # execution
  device: auto                # auto | cpu | cuda
  torch_threads: 1            # see docs/ppo.md: 2 threads collapse when another process holds a core
