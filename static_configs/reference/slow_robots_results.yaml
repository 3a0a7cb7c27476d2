# The slow-robot world's results (SPEC section 3 before it followed FoodCollector: robots
# capped at 5 units/s, laser radius 1; static_configs/experiments/slow_robots.yaml), for
# REPORT.md to print beside a sweep of the current world. From docs/RESULTS.md as committed
# at e4db0ce: `ism-lab reproduce --seeds 3` at commit 17926b6, 3 layouts x 3 modes x 3 seeds,
# 2.5 M steps, 4 robots, evaluated with 3, 4, 5 robots (50 episodes, sampled actions).
# Values: mean over seeds [95% bootstrap interval]. Never used by tests as expected values.
source: "ISM Lab, slow-robot world (commit 17926b6, 3 seeds)"
# Table I: the paper's statistic (max over seeds and windows) and the final average reward
table1:
  open:
    local: {max: 38.5, final: [28.5, 26.9, 30.3]}
    global: {max: 45.5, final: [41.8, 39.1, 44.4]}
    shared: {max: 44.2, final: [40.8, 40.0, 42.2]}
  simple_walls:
    local: {max: 39.3, final: [31.0, 26.9, 35.3]}
    global: {max: 31.0, final: [27.6, 27.2, 28.4]}
    shared: {max: 32.7, final: [29.2, 28.1, 30.1]}
  office:
    local: {max: 27.2, final: [24.3, 23.3, 24.9]}
    global: {max: 22.7, final: [17.9, 14.2, 20.8]}
    shared: {max: 24.8, final: [21.9, 20.6, 23.2]}
# Table II: team score per episode by team size
table2_team_score:
  3:
    open: {local: [95.4, 84.1, 105.8], global: [133.9, 125.9, 141.1], shared: [131.0, 127.4, 133.0]}
    simple_walls: {local: [101.3, 87.8, 109.0], global: [79.9, 75.6, 85.5], shared: [95.7, 92.5, 101.2]}
    office: {local: [89.9, 83.1, 93.6], global: [66.1, 58.6, 72.3], shared: [81.8, 76.8, 89.2]}
  4:
    open: {local: [129.5, 104.5, 152.9], global: [182.2, 177.8, 184.7], shared: [173.8, 168.5, 178.2]}
    simple_walls: {local: [147.9, 143.8, 153.5], global: [121.2, 116.8, 123.6], shared: [136.1, 127.9, 144.0]}
    office: {local: [125.2, 123.8, 127.2], global: [93.0, 88.3, 101.4], shared: [108.1, 106.1, 110.5]}
  5:
    open: {local: [159.0, 136.5, 189.4], global: [235.2, 224.9, 246.8], shared: [221.1, 204.0, 232.1]}
    simple_walls: {local: [188.9, 176.8, 195.9], global: [155.0, 148.3, 165.1], shared: [171.2, 160.5, 187.6]}
    office: {local: [153.8, 149.3, 156.4], global: [122.0, 111.6, 135.5], shared: [136.4, 129.5, 148.3]}
