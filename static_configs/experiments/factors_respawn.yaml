# Issue 29, point 5 (planned, not run here: docs/PLAN.md): why the paper's ordering does
# not come back. One arm of the factor study: FoodCollector's robots, a used item reappearing after 5 s instead of at once (world.respawn_delay;
# SPEC section 1: 0 is the paper's training, a positive delay its "reappear at a low speed").
# The arms (factors_fast, factors_slow, factors_respawn) share everything else: one
# commit, the default encoder, the paper's 2.5 M agent steps, open and office, Local,
# ISM-Global and ISM-Shared, seeds 30-34. The factor table (ism-lab factors, docs/PLAN.md)
# sets each arm's gain of the ISM over Local against factors_fast's.
#   ism-lab reproduce --config static_configs/experiments/factors_respawn.yaml --out runs/reproduce/factors_respawn
name: factors_respawn
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
  world.respawn_delay: 5.0
layouts: [open, office]
modes: [local, global, shared]
seeds: 5
first_seed: 30
eval:
  robots: [4]
  steps: 50000
  n_envs: 50
  sampled: true
  baselines: []
  seed_offset: 100000
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# Declared before the runs (ism_lab/sweep/endpoint.py).
primary:
  question: "In this world, do ISM-Global and ISM-Shared score above Local-MARL in the open and the office?"
  measure: team_score
  robots: 4
  actions: sampled
  policy: final
  episodes: 50
  versus: local
  family: sweep
