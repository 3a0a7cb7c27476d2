# Issue 29, point 3 (planned, not run here: docs/PLAN.md): the budget of the occlusion
# replication (occlusion_replication.yaml): its five methods in the office with walls that
# block the view, 3 seeds of up to 10 M agent steps; the stopping rule and its reading
# as convergence_pilot.yaml's.
#   ism-lab reproduce --config static_configs/experiments/convergence_pilot_occlusion.yaml \
#       --out runs/reproduce/convergence_pilot_occlusion
name: convergence_pilot_occlusion
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 10000000
  ppo.checkpoint_interval: 2500000   # a checkpoint at the paper's 2.5 M, evaluated there too (eval.checkpoints)
  ppo.keep_checkpoints: 4
  ppo.torch_threads: 1
  world.sensing.occlusion: true
layouts: [office]
modes: [local, global, shared, mappo, commnet]
seeds: 3
first_seed: 20                  # seeds no other sweep used (the replication takes 10-19)
eval:
  robots: [4]
  steps: 50000
  n_envs: 50
  sampled: true
  baselines: []
  seed_offset: 100000
  checkpoints: [2500000]         # the paper's budget too, beside the final policy (drop it if the budget is 2.5 M)
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# The one number the verdict rests on (ism_lab/sweep/endpoint.py): declared before the runs.
primary:
  question: "At what budget, up to 10 M agent steps, does the office's training curve stop rising with occlusion?"
  measure: converged_budget
  policy: final
  tail: 0.2                     # the stopping rule: the last 20 % of training (the budget's last fifth) ...
  gain: 0.02                    # ... gains under 2 % of the reward at the budget
