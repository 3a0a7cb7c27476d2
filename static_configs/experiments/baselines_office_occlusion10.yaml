# Issue 19: the office with occlusion at 10 seeds, the setting where the methods differ
# most and 5 seeds leave the comparison open: Local-MARL, ISM-Shared, MAPPO and CommNet,
# 2.5 M agent steps with 4 robots each, evaluated with 3, 4 and 5 robots. Seeds 0-4 are
# baselines_occlusion.yaml's trials (the same settings): take them, train seeds 5-9.
#   ism-lab reproduce --config static_configs/experiments/baselines_office_occlusion10.yaml \
#       --reuse runs/reproduce/baselines_occlusion --out runs/reproduce/baselines_office_occlusion10
name: baselines_office_occlusion10
experiment: default.yaml
overrides:                      # as baselines_occlusion.yaml
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
  world.sensing.occlusion: true
layouts: [office]
modes: [local, shared, mappo, commnet]
seeds: 10
first_seed: 0
eval:
  robots: [3, 4, 5]
  steps: 50000
  n_envs: 50
  sampled: true
  baselines: [random, greedy]
  seed_offset: 100000
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# The one number the verdict rests on and the family Holm corrects over (ism_lab/sweep/endpoint.py).
primary:
  question: "In the office with walls that block the view, does ISM-Shared, MAPPO or CommNet score above Local-MARL (10 seeds)?"
  measure: team_score           # evaluation: team score per episode of the team
  robots: 4                     # the training team
  actions: sampled
  policy: final
  episodes: 50
  versus: local
  family: sweep
  declared_after_runs: true     # written in issue 29, after the trials ran: the measure the docs already quoted
