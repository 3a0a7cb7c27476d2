# The world of ISM Lab before SPEC section 3 followed FoodCollector's MoveAgent: robots
# capped at 5 units/s, drag 1/s, no soft slow-down, firing only halves the push, frozen
# robots stop dead, a laser of radius 1. docs/RESULTS.md's "slow robots" columns were made
# with it (commit 17926b6); train or reproduce with it to compare:
#   ism-lab train --config static_configs/experiments/slow_robots.yaml --run-dir runs/slow
# Two details of the new code differ from the old one (so runs are alike, not
# bit-identical): drag now scales the push of the same step (x 0.98), and touching is
# tested over the whole decision, not only where the robot ends (at 0.5 units per
# decision that adds the rare graze the old test missed).
name: slow_robots
layout: open
mode: shared
seed: 0
world:
  max_speed: 5.0
  drag: 1.0
  slowdown_factor: 1.0
  laser_velocity_factor: 1.0
  frozen_velocity_factor: 0.0
  laser: {radius: 1.0}
ism: {}
ppo:
  encoder: mlp                # the network of those results (before encoders existed)
