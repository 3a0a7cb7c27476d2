# Issue 27: what does the async pipeline's one update of policy lag cost? ppo.pipeline is
# the factor, everything else as baselines.yaml: Local-MARL and ISM-Shared in the open
# warehouse and the office, 5 seeds of 2.5 M agent steps with 4 robots, Table II's
# evaluation, and each policy evaluated again under its own layouts as conditions, so that
# `ism-lab compare` pairs the two arms' team scores with an interval per cell (the final
# rewards with their intervals are in each arm's REPORT.md). This is the async arm; the
# other is pipeline_sync.yaml. Async becomes the default of `ism-lab train` and the
# dashboard only if no interval shows it worse (docs/ppo.md).
#   ism-lab reproduce --config static_configs/experiments/pipeline_sync.yaml \
#       --reuse runs/reproduce/baselines --out runs/reproduce/pipeline_sync   # baselines' trials are sync
#   ism-lab reproduce --config static_configs/experiments/pipeline_async.yaml --out runs/reproduce/pipeline_async
#   ism-lab compare runs/reproduce/pipeline_sync runs/reproduce/pipeline_async
name: pipeline_async
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1          # per side in async: the learner and its collector, two cores a trial
  ppo.pipeline: async
layouts: [open, office]
modes: [local, shared]
seeds: 5
first_seed: 0
eval:                           # as baselines.yaml
  robots: [3, 4, 5]
  steps: 50000
  n_envs: 50
  sampled: true
  baselines: [random, greedy]
  seed_offset: 100000
conditions:
  - grid:                       # the own settings again, as conditions `ism-lab compare` can pair
      layout: [open, office]
    robots: 4
primary:                        # declared before the runs. The pipeline question itself is the two arms'
                                # `ism-lab compare` (docs/ppo.md); within this arm, as baselines.yaml:
  question: "With the async pipeline, does ISM-Shared score above Local-MARL?"
  measure: team_score
  robots: 4
  actions: sampled
  policy: final
  episodes: 50
  versus: local
  family: sweep
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
