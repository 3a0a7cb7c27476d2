# Issue 30's study (docs/PLAN.md, "Interventions"): the team changes mid-training, 4 -> 6 -> 3
# robots, at a third and two thirds of the paper's 2.5 M agent steps.
- step: 833334
  change: {kind: team_size, value: 6}
- step: 1666667
  change: {kind: team_size, value: 3}
