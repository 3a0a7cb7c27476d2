# The default experiment: the paper's setup (SPEC sections 1-7), open warehouse,
# 4 robots, ISM-Shared. Every key can be overridden, e.g. --set world.n_packages=30.
name: default
layout: open
mode: shared
seed: 0
world: {}
ism: {}
ppo: {}
