# `ism-lab reproduce --quick`: the whole pipeline of paper.yaml (sweep on Ray, resume,
# evaluation, report, figures) on a budget of seconds per trial. The numbers mean
# nothing; the CI test checks that every one of them is traceable to its run folder.
name: paper_quick
experiment: default.yaml
overrides:
  world.n_robots: 4
  world.episode_length: 100     # short episodes, so a few thousand steps end several
  ppo.max_steps: 4096
  ppo.n_envs: 4                 # 4 worlds x 4 robots x 32 steps = 512 steps per update
  ppo.time_horizon: 32
  ppo.batch_size: 256
  ppo.summary_freq: 512
  ppo.checkpoint_interval: 2048
  ppo.torch_threads: 1
layouts: [open, office]
modes: [local, global, shared]
seeds: 2
first_seed: 0
eval:
  robots: [3, 4, 5]
  steps: 400                    # 4 worlds x 100 decisions: one episode each
  n_envs: 4
  sampled: true
  baselines: [random, greedy]
  seed_offset: 100000
report:
  final_windows: 2
  bootstrap_samples: 2000
  confidence: 0.95
  actions: sampled
# The one number the verdict rests on and the family Holm corrects over (ism_lab/sweep/endpoint.py).
primary:
  question: "Do ISM-Global and ISM-Shared score above Local-MARL (the pipeline end to end, tiny budget)?"
  measure: team_score           # evaluation: team score per episode of the team
  robots: 4                     # the training team
  actions: sampled
  policy: final
  episodes: 4
  versus: local
  family: sweep
