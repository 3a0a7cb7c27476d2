# (c) Walls that block the view, trained with: the office (the layout where walls hide
# most), every mode trained with world.sensing.occlusion on, evaluated with it on (their
# own setting) and off. The same modes trained without occlusion (the paper sweep's)
# are evaluated with it on in comm_network.yaml; the condition `occlusion: true` (their
# own setting again) is here so that `ism-lab compare` pairs the two:
#   ism-lab compare runs/reproduce/comm_network runs/reproduce/comm_occlusion
#   ism-lab reproduce --config static_configs/experiments/comm_occlusion.yaml \
#       --out runs/reproduce/comm_occlusion
name: comm_occlusion
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
  world.sensing.occlusion: true
layouts: [office]
modes: [local, shared]          # the two a deployment without a ceiling camera chooses between
seeds: 3
first_seed: 0
eval:
  robots: [4]
  steps: 20000                  # 20 episodes per condition and trial (intervals are over seeds)
  n_envs: 20
  sampled: true
  baselines: []
  seed_offset: 100000
conditions:
  - grid:
      world.sensing.occlusion: [true, false]
    robots: 4
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# The one number the verdict rests on and the family Holm corrects over (ism_lab/sweep/endpoint.py).
primary:
  question: "Trained with walls that block the view, does ISM-Shared score above Local-MARL?"
  measure: team_score           # evaluation: team score per episode of the team
  robots: 4                     # the training team
  actions: sampled
  policy: final
  episodes: 20
  versus: local
  family: sweep
  declared_after_runs: true     # written in issue 29, after the trials ran: the measure the docs already quoted
