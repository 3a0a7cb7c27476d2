# (b) Does training over a lossy network buy robustness? ISM-Shared trained while half
# of the uploads are lost (comm.drop 0.5), evaluated over the same grid of drop rates and
# delays as comm_network.yaml's perfect-network policies. Local-MARL and ISM-Global have
# no radio: theirs are the paper sweep's trials (--reuse), the reference lines.
#   ism-lab reproduce --config static_configs/experiments/comm_trained_drop.yaml \
#       --reuse runs/reproduce/paper --out runs/reproduce/comm_trained_drop
name: comm_trained_drop
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
  comm.drop: 0.5                # trained over a network that loses half the uploads
layouts: [open, simple_walls, office]   # as comm_network.yaml's perfect-network policies
modes: [local, global, shared]
seeds: 3                        # seeds 0-2 (the paper sweep's first three)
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
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# The one number the verdict rests on and the family Holm corrects over (ism_lab/sweep/endpoint.py).
primary:
  question: "How much do policies trained over a lossy network lose under each network condition?"
  measure: condition_change     # each condition minus the same policies' own setting, paired by seed
  robots: 4
  actions: sampled
  policy: final
  episodes: 20
  family: sweep
  declared_after_runs: true     # written in issue 29, after the trials ran: the measure the docs already quoted
