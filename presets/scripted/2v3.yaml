# Scripted defenders' settings for 2v3 (policies/settings.py), chosen on
# training episodes by
#   python benchmarks/cover.py --case 2v3 --candidates 40 --episodes 3000 --screen 500 --check-episodes 4000 --threads 1 --write presets/scripted/2v3.yaml
# assign: the best single setting when it beat the previous default on other
# training episodes by more than both 95 % intervals; lookahead.variants: the
# greedy cover, each over assign's settings. Selection SR of the first k
# variants: 93.67%, 98.73%, 99.73%, 99.97%, 100.00%
assign:
  slack_cap: 16.0
  makespan_weight: 0.05
  total_weight: 0.1
  keep_bonus: 1.0
  hold_radii: [40.0]
lookahead:
  variants:
  - {}
  - hold_radii: []
    idle: guard
    keep_bonus: 0.0
    makespan_weight: 0.4
    near_dist: 15.0
    slack_cap: 2.0
    total_weight: 0.0
  - approach_speeds: [9.0, 12.0]
    avoid_dist: 4.0
    hold_radii: []
    idle: guard
    keep_bonus: 0.0
    makespan_weight: 0.2
    total_weight: 0.0
  - approach_speeds: [9.0, 12.0]
    avoid_dist: 4.0
    hold_radii: [30.0, 50.0]
    keep_bonus: 0.5
    makespan_weight: 0.4
    near_dist: 15.0
    slack_cap: 4.0
    total_weight: 0.0
  - hold_radii: [25.0, 40.0, 55.0]
    keep_bonus: 0.0
    makespan_weight: 0.2
    slack_cap: 4.0
    total_weight: 0.0
