# ISM-Shared in the real world (docs/COMMUNICATION.md): the paper sweep's policies, all
# trained over a perfect network, evaluated again
#   (a) with lost and late uploads (ISM-Shared; Local-MARL and ISM-Global are the
#       reference: they have no radio),
#   (c) with walls that block the view (occlusion), every mode,
#   (d) on the other layouts and on warehouse_aisles, which no trial trained on.
# The trials are the paper sweep's: take them instead of training them again with
#   ism-lab reproduce --config static_configs/experiments/comm_network.yaml \
#       --reuse runs/reproduce/paper --out runs/reproduce/comm_network
name: comm_network
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
layouts: [open, simple_walls, office]
modes: [local, global, shared]
seeds: 3                        # seeds 0-2 of the paper sweep (--seeds 5 for all of them)
first_seed: 0
eval:
  robots: [4]                   # the own-setting reference for every condition
  steps: 20000                  # 20 episodes per condition and trial (intervals are over seeds)
  n_envs: 20
  sampled: true
  baselines: []
  seed_offset: 100000
conditions:
  - grid:
      comm.drop: [0.0, 0.25, 0.5, 0.75, 0.9]
      comm.delay: [0, 5, 20]
    modes: [shared]
    robots: 4
  - grid:
      world.sensing.occlusion: [true]
    robots: 4
  - grid:
      layout: [open, simple_walls, office, warehouse_aisles]
    robots: 4
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# The one number the verdict rests on and the family Holm corrects over (ism_lab/sweep/endpoint.py).
primary:
  question: "How much do the paper sweep's policies lose under lost and late uploads, occlusion and other layouts?"
  measure: condition_change     # each condition minus the same policies' own setting, paired by seed
  robots: 4
  actions: sampled
  policy: final
  episodes: 20
  family: sweep
  declared_after_runs: true     # written in issue 29, after the trials ran: the measure the docs already quoted
