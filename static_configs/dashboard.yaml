# `ism-lab serve` settings. Every key is optional; the values below are the defaults.
# The world, ISM and PPO settings come from the experiment file; the dashboard only
# says what starts on screen and how the GUI and the trainers share the machine.

experiment: static_configs/experiments/default.yaml   # base config for every mode
runs_dir: runs/dashboard      # each mode gets its own run folder below this
mode: shared                  # mode shown (and trained) at start: local | global | shared
layout: open                  # open | simple_walls | office | path to a layout file
team_size: 4                  # robots per world, 1 to 16
seed: 0
target_steps: 2500000         # the paper's 2.5 M robot decisions: progress bar and ETA
train_all_modes: false        # false: only the mode on screen trains (the others wait
                              # with their progress kept); true: all three train at once
start_modes: [shared]         # trainer processes started at launch; others on first use
watch_speed: 1.0              # live-world decisions at 10/s times this (1 = real time)
scene_hz: 30                  # scene sync rate (browser updates per second)
ism_hz: 5                     # heatmap refresh rate
plot_hz: 2                    # plots and status refresh rate
weights_every_s: 2.0          # how often a trainer sends its policy to the live world
trainer_threads: null         # torch threads of the training mode (null: the experiment's ppo.torch_threads, as `ism-lab train`)
trainer_nice: 0               # 0: training takes a full share of the CPU; up to 19 it gives way to the GUI
