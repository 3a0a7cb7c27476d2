# Issue 30, point 4 (running: docs/PLAN.md, "Interventions"): the study's
# sweep in the office layout, without a schedule, and each arm the same sweep with one
# (--schedule static_configs/schedules/<arm>.yaml --out runs/reproduce/interventions_<arm>);
# `ism-lab compare` sets each arm against this one over the same seeds.
#   ism-lab reproduce --config static_configs/experiments/interventions_office.yaml \
#       --out runs/reproduce/interventions_office
# Its trials are also factors_fast's Local-MARL and ISM-Shared trials (the same config,
# seeds 30-34, tests/test_study_files.py): trained here at the arms' commit, they are
# taken into factors_fast with --reuse and evaluated there with its conditions.
name: interventions_office
experiment: default.yaml
overrides:
  world.n_robots: 4
  ppo.max_steps: 2500000
  ppo.torch_threads: 1
layouts: [office]
modes: [local, shared]
seeds: 5
first_seed: 30                  # factors_fast's seeds: these trials are its trials of these two modes (--reuse)
eval:
  robots: [4]
  steps: 50000
  n_envs: 50
  sampled: true
  baselines: []
  seed_offset: 100000
conditions:                     # what `ism-lab compare` sets arm against arm: the teams of 3, 4 and 5, in the fixed office and the changing one
  - grid: {layout: [office, office_doors]}
    robots: 3
  - grid: {layout: [office, office_doors]}
    robots: 4
  - grid: {layout: [office, office_doors]}
    robots: 5
report:
  final_windows: 3
  bootstrap_samples: 10000
  confidence: 0.95
  actions: sampled
# Declared before the runs (ism_lab/sweep/endpoint.py). Within a sweep: ISM-Shared against
# Local. The study's own question (an arm against this sweep, same seeds) is declared in
# docs/PLAN.md and answered by `ism-lab compare`.
primary:
  question: "With or without this sweep's schedule, does ISM-Shared score above Local-MARL with the training team?"
  measure: team_score
  robots: 4
  actions: sampled
  policy: final
  episodes: 50
  versus: local
  family: sweep
