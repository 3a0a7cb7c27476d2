# Issue 29, point 4 (planned, not run here: docs/PLAN.md): the occlusion question,
# replicated. The office with walls that block the view, all five methods (ISM-Global,
# never run there, included), fresh seeds 10-19 (not those of the earlier claim), one
# commit, at the budget convergence_pilot_occlusion.yaml finds: ppo.max_steps below is
# the pilot's cap until the pilot has run; set it to the pilot's office budget (and
# write which commit and budget into docs/RESULTS.md) before this sweep starts.
#   ism-lab reproduce --config static_configs/experiments/occlusion_replication.yaml \
#       --out runs/reproduce/occlusion_replication
name: occlusion_replication
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 10000000       # THE PILOT'S OFFICE BUDGET, once known (10 M: the pilot's cap)
  ppo.checkpoint_interval: 2500000   # the paper's 2.5 M kept, so it can be reported beside the budget
  ppo.keep_checkpoints: 4
  ppo.torch_threads: 1
  world.sensing.occlusion: true
layouts: [office]
modes: [local, global, shared, mappo, commnet]
seeds: 10
first_seed: 10
eval:
  robots: [3, 4, 5]
  steps: 50000
  n_envs: 50
  sampled: true
  baselines: [random, greedy]
  seed_offset: 100000
  checkpoints: [2500000]         # the paper's budget too, beside the final policy (drop it if the budget is 2.5 M)
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# Declared before the runs (ism_lab/sweep/endpoint.py): the verdict of docs/RESULTS.md's
# occlusion question becomes this one's.
primary:
  question: "In the office with walls that block the view, does ISM-Global, ISM-Shared, MAPPO or CommNet score above Local-MARL?"
  measure: team_score           # evaluation: team score per episode of the team
  robots: 4                     # the training team
  actions: sampled              # as the earlier sweeps' headline (deterministic: secondary)
  policy: final
  episodes: 50
  versus: local
  family: sweep                 # Holm over the four comparisons against Local
