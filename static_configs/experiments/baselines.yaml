# Issue 19: two baselines beside the paper's three methods (docs/BASELINES.md).
#   MAPPO:   centralised training, decentralised execution; the critic alone reads
#            ISM-Global beside the robot's observation (does the map help when only the
#            critic reads it?)
#   CommNet: each robot sends a learned 16-float message every decision and reads the
#            mean of its teammates' (messages learned end to end instead of a map)
# Open warehouse and office, walls see-through (the paper's setting), 5 seeds of 2.5 M
# agent steps with 4 robots, evaluated with 3, 4 and 5 robots. Local-MARL, ISM-Global and
# ISM-Shared are the paper sweep's trials (the same settings): take them, do not train them
# again. The office with walls that block the view: baselines_occlusion.yaml.
#   ism-lab reproduce --config static_configs/experiments/baselines.yaml \
#       --reuse runs/reproduce/paper --out runs/reproduce/baselines
#   ism-lab reproduce --config static_configs/experiments/baselines.yaml --plan   # what it would run
name: baselines
experiment: default.yaml
overrides:                      # as paper.yaml, so its trials are reused
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
layouts: [open, office]
modes: [local, global, shared, mappo, commnet]
seeds: 5
first_seed: 0
eval:                           # as paper.yaml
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
  question: "Does any of ISM-Global, ISM-Shared, MAPPO and CommNet score above Local-MARL with see-through sensing?"
  measure: team_score           # evaluation: team score per episode of the team
  robots: 4                     # the training team
  actions: sampled
  policy: final
  episodes: 50
  versus: local
  family: sweep
  declared_after_runs: true     # written in issue 29, after the trials ran: the measure the docs already quoted
