# The paper's sweep (Sec. IV, Tables I and II, Figs. 3 and 4): every layout x mode x seed
# is trained with 4 robots for 2.5 M agent steps (robot decisions), then its policy runs
# with 3, 4 and 5 robots next to the random and greedy baselines.
#   ism-lab reproduce                          # this file
#   ism-lab reproduce --seeds 3 --layouts open # part of it; a rerun adds the rest
# The paper ran 11 seeds; 5 here by default (--seeds 11 for the paper's count).
name: paper
experiment: default.yaml        # base experiment (relative to this file): SPEC defaults
overrides:                      # dotted keys applied to every trial's experiment
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1          # each trial declares this many CPUs to Ray
layouts: [open, simple_walls, office]
modes: [local, global, shared]
seeds: 5
first_seed: 0
eval:
  robots: [3, 4, 5]
  steps: 50000                  # team decision steps per team size: 50 episodes of 1000
  n_envs: 50                    # 50 worlds x 1000 decisions: each world one whole episode
  sampled: true                 # sampled actions too (ML-Agents' default at inference)
  baselines: [random, greedy]
  seed_offset: 100000           # seed s is evaluated on worlds seeded 100000 + s
report:
  final_windows: 3              # final reward: mean of the last 3 windows in which episodes ended
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled              # which trained-policy evaluation Table II shows
# The one number the verdict rests on and the family Holm corrects over (ism_lab/sweep/endpoint.py).
primary:
  question: "Do ISM-Global and ISM-Shared score above Local-MARL in every layout (the paper's claim)?"
  measure: team_score           # evaluation: team score per episode of the team
  robots: 4                     # the training team
  actions: sampled
  policy: final
  episodes: 50
  versus: local
  family: sweep
  declared_after_runs: true     # written in issue 29, after the trials ran: the measure the docs already quoted
