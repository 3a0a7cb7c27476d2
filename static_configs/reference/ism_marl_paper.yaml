# What the paper (Siddiqua et al., ISM-MARL; /work/shared/paper/ism_marl_paper.txt)
# reports, for REPORT.md to print beside our numbers. Never used by tests as expected
# values. Layout names are ours: open = "open space / open warehouse", simple_walls =
# "simple walls", office = "complex walls / office buildings".
source: "Siddiqua et al., Information Sharing for Cooperative Robots via Multi-Agent Reinforcement Learning"
runs: "11 seeds per layout and mode (Sec. IV-A), 2.5 M steps, 4 robots"

# Table I: maximum average reward during training (4 robots), over 11 runs
table1:
  open:         {local: 120, global: 139, shared: 132}
  simple_walls: {local: 101, global: 105, shared: 101}
  office:       {local: 86,  global: 95,  shared: 98}

# Table II: 50,000-step evaluation of the best model per layout and method with unseen
# team sizes: [packages, trash, inc (%) of the team score over Local]
table2:
  3:
    open:         {local: [164.60, 3.80, null], global: [181.20, 0.00, 9.91],  shared: [213.00, 3.60, 30.34]}
    simple_walls: {local: [110.30, 1.40, null], global: [151.40, 0.20, 37.96], shared: [113.40, 2.40, 4.60]}
    office:       {local: [60.60, 2.40, null],  global: [80.00, 0.20, 29.16],  shared: [85.00, 5.40, 44.16]}
  5:
    open:         {local: [290.40, 3.40, null], global: [335.40, 0.00, 14.56], shared: [232.71, 1.86, 14.04]}
    simple_walls: {local: [206.20, 0.80, null], global: [209.80, 0.40, 2.98],  shared: [220.00, 5.20, 7.44]}
    office:       {local: [116.60, 4.40, null], global: [146.80, 1.20, 22.61], shared: [165.00, 13.6, 46.96]}

# Sec. IV-C text (Fig. 4): average score per robot of 4-robot teams
fig4_per_robot:
  4:
    open:         {local: 100, global: 117, shared: 134}
    simple_walls: {local: 76,  global: 94,  shared: 88}
    office:       {local: 48,  global: 63,  shared: 86}

notes:
  - "Table II's '50,000 steps' has no stated unit. Its team scores are about one episode's worth (4-robot open Local: 100 per robot in the text, against Table I's 120 per robot-episode), so this report shows ours per episode (evaluation totals / (steps / episode length)); the % increase does not depend on the unit."
  - "Table II, 5 robots, open, ISM-Shared lists fewer packages than Local (232.71 vs 290.40) yet +14.04 %; the paper's row is inconsistent with itself."
  - "Sec. IV-B's text gives 78 for ISM-Global in the office, Table I gives 95; SPEC section 8 uses the table."
  - "The paper evaluates the best model per layout and method; Table II below shows the mean over all seeds (with intervals) and, as the paper does, the best seed's policy (highest maximum training reward)."
