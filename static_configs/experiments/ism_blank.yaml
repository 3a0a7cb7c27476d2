# Ablation (docs/RESULTS.md): do the trained ISM policies use the matrix at all? The paper
# sweep's ISM-Global and ISM-Shared policies evaluated again with the matrix blanked
# (counts x 1e-6: every cell reads 0 to the network) beside their own setting. A policy
# that scores the same without it has learned to ignore it.
#   ism-lab reproduce --config static_configs/experiments/ism_blank.yaml \
#       --reuse runs/reproduce/paper --out runs/reproduce/ism_blank
name: ism_blank
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
layouts: [open, simple_walls, office]
modes: [global, shared]
seeds: 5
first_seed: 0
eval:
  robots: [4]
  steps: 50000                  # as the paper sweep: 50 episodes
  n_envs: 50
  sampled: true
  baselines: []
  seed_offset: 100000
conditions:
  - grid:
      ism.scale: [1.0e-6]
    robots: 4
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# The one number the verdict rests on and the family Holm corrects over (ism_lab/sweep/endpoint.py).
primary:
  question: "Do the ISM policies lose score when their matrix is blanked?"
  measure: condition_change     # each condition minus the same policies' own setting, paired by seed
  robots: 4
  actions: sampled
  policy: final
  episodes: 50
  family: sweep
  declared_after_runs: true     # written in issue 29, after the trials ran: the measure the docs already quoted
