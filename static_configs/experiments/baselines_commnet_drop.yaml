# Issue 19: CommNet and ISM-Shared over a lossy network, in the office with walls that
# block the view: every trained policy of the two (trained over a perfect network)
# evaluated under comm_network.yaml's grid of upload drop rates and delays. Both radios
# follow the same network model (comm, ism_lab/ism/hub.py and ism_lab/ism/relay.py): a
# dropped message or an offline robot leaves CommNet's mean; a late message (delay > 0)
# arrives after its decision and is lost, so CommNet's robots then hear no one, while
# ISM-Shared's hub keeps the last uploads it got. Local-MARL and MAPPO (no radio) are the
# reference bands of the figure. The trials are baselines_occlusion.yaml's: take them.
#   ism-lab reproduce --config static_configs/experiments/baselines_commnet_drop.yaml \
#       --reuse runs/reproduce/baselines_occlusion --out runs/reproduce/baselines_commnet_drop
name: baselines_commnet_drop
experiment: default.yaml
overrides:                      # as baselines_occlusion.yaml
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
  world.sensing.occlusion: true
layouts: [office]
modes: [local, shared, mappo, commnet]
seeds: 5
first_seed: 0
eval:
  robots: [4]                   # the own-setting reference for every condition
  steps: 20000                  # 20 episodes per condition and trial, as comm_network.yaml
  n_envs: 20
  sampled: true
  baselines: []
  seed_offset: 100000
conditions:
  - grid:                       # comm_network.yaml's grid
      comm.drop: [0.0, 0.25, 0.5, 0.75, 0.9]
      comm.delay: [0, 5, 20]
    modes: [shared, commnet]
    robots: 4
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# The one number the verdict rests on and the family Holm corrects over (ism_lab/sweep/endpoint.py).
primary:
  question: "How much do the office's occlusion policies lose under lost and late messages, against their own setting?"
  measure: condition_change     # each condition minus the same policies' own setting, paired by seed
  robots: 4
  actions: sampled
  policy: final
  episodes: 20
  family: sweep
  declared_after_runs: true     # written in issue 29, after the trials ran: the measure the docs already quoted
