# Issue 19, the office with walls that block the view (world.sensing.occlusion), where
# ISM-Shared's matrix holds only what the robots can see: MAPPO and CommNet beside
# Local-MARL and ISM-Shared, 5 seeds of 2.5 M agent steps with 4 robots, evaluated with
# 3, 4 and 5 robots. Local-MARL and ISM-Shared are comm_occlusion_office5's trials (the
# same settings; docs/COMMUNICATION.md): take them. See-through floors: baselines.yaml.
#   ism-lab reproduce --config static_configs/experiments/baselines_occlusion.yaml \
#       --reuse runs/reproduce/comm_occlusion_office5 --out runs/reproduce/baselines_occlusion
name: baselines_occlusion
experiment: default.yaml
overrides:                      # as comm_occlusion.yaml, so its trials are reused
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
  world.sensing.occlusion: true
layouts: [office]
modes: [local, shared, mappo, commnet]   # ISM-Global needs a ceiling camera: walls hide nothing from it
seeds: 5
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
  question: "In the office with walls that block the view, does ISM-Shared, MAPPO or CommNet score above Local-MARL (5 seeds)?"
  measure: team_score           # evaluation: team score per episode of the team
  robots: 4                     # the training team
  actions: sampled
  policy: final
  episodes: 50
  versus: local
  family: sweep
  declared_after_runs: true     # written in issue 29, after the trials ran: the measure the docs already quoted
