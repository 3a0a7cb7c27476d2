# Issue 19: the 8/16-channel arm of cnn_width.yaml: the default cnn, i.e. the open-warehouse
# Local-MARL and ISM-Shared trials of baselines.yaml (the same settings; the paper sweep's
# would do too, but its run folders are gone): take them, evaluate them as cnn_width.yaml
# evaluates its 16/32 ones, then compare the two sweeps:
#   ism-lab reproduce --config static_configs/experiments/cnn_width_base.yaml \
#       --reuse runs/reproduce/baselines --out runs/reproduce/cnn_width_base
#   ism-lab compare runs/reproduce/cnn_width_base runs/reproduce/cnn_width
name: cnn_width_base
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
  ppo.cnn_channels: [8, 16]     # the default (default.yaml): the paper sweep's trials
layouts: [open]
modes: [local, shared]
seeds: 5
first_seed: 0
eval:
  robots: [3, 4, 5]
  steps: 50000
  n_envs: 50
  sampled: true
  baselines: [random, greedy]
  seed_offset: 100000
conditions:
  - grid:                       # the own setting again, as a condition `ism-lab compare` can pair
      layout: [open]
    robots: 4
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# The one number the verdict rests on and the family Holm corrects over (ism_lab/sweep/endpoint.py).
primary:
  question: "With the cnn at 8/16 channels (the default), does ISM-Shared score above Local-MARL in the open?"
  measure: team_score           # evaluation: team score per episode of the team
  robots: 4                     # the training team
  actions: sampled
  policy: final
  episodes: 50
  versus: local
  family: sweep
  declared_after_runs: true     # written in issue 29, after the trials ran: the measure the docs already quoted
