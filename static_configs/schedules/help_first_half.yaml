# Issue 30's study (docs/PLAN.md, "Interventions"): a person's help during the first half of
# training: every second update (20,480 agent steps), each robot with no package in reach gets
# one moved to within its sight (help_idle: the item count stays the same).
- step: 0
  every: 20480
  until: 1250000
  change: {kind: help_idle, object: package}
