# Issue 29, point 3 (planned, not run here: docs/PLAN.md): at what budget do the curves
# stop rising? The paper's three methods in its three layouts, see-through sensing, 3
# seeds of up to 10 M agent steps. The report applies the declared stopping rule to the
# mean curve over seeds of each layout and mode and gives the first budget from which it
# holds to the end; a layout's budget is the largest over its modes.
#   ism-lab reproduce --config static_configs/experiments/convergence_pilot.yaml \
#       --out runs/reproduce/convergence_pilot
name: convergence_pilot
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 10000000
  ppo.checkpoint_interval: 2500000   # a checkpoint at the paper's 2.5 M, evaluated there too (eval.checkpoints)
  ppo.keep_checkpoints: 4
  ppo.torch_threads: 1
layouts: [open, simple_walls, office]
modes: [local, global, shared]
seeds: 3
first_seed: 20                  # seeds no other sweep used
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
  question: "At what budget, up to 10 M agent steps, does each layout's training curve stop rising?"
  measure: converged_budget
  policy: final
  tail: 0.2                     # the stopping rule: the last 20 % of training (the budget's last fifth) ...
  gain: 0.02                    # ... gains under 2 % of the reward at the budget
