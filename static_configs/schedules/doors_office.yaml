# Issue 30's study (docs/PLAN.md, "Interventions"): a changing office, its two corridor doors
# closing for a quarter of every 1,000 decisions (static_configs/layouts/office_doors.yaml),
# for the whole of training; the trials stay named by the office they are evaluated in.
- step: 0
  change: {kind: layout, value: office_doors}
