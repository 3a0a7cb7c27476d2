# Issue 30's study (docs/PLAN.md, "Interventions"): a curriculum, the open warehouse for the
# first half of the paper's 2.5 M agent steps, then the office (the sweep's layout) to the end.
- step: 0
  change: {kind: layout, value: open}
- step: 1250000
  change: {kind: layout, value: office}
