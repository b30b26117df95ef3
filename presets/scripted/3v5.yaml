# Scripted defenders' settings for 3v5 (policies/settings.py), chosen on
# training episodes by
#   python benchmarks/cover.py --case 3v5 --candidates 30 --episodes 3000 --screen 500 --check-episodes 4000 --threads 1 --write presets/scripted/3v5.yaml
# assign: the best single setting when it beat the previous default on other
# training episodes by more than both 95 % intervals; lookahead.variants: the
# greedy cover, each over assign's settings. Selection SR of the first k
# variants: 93.23%, 98.83%, 99.70%, 99.90%, 99.97%, 100.00%
assign: {}
lookahead:
  variants:
  - {}
  - approach_speeds: [9.0, 12.0]
    avoid_dist: 4.0
    hold_radii: []
    idle: guard
    slack_cap: 16.0
  - avoid_dist: 4.0
    hold_radii: [20.0, 35.0, 50.0, 65.0]
    idle: guard
    keep_bonus: 1.0
    makespan_weight: 0.4
    near_dist: 15.0
    total_weight: 0.05
  - approach_speeds: [9.0, 12.0]
    hold_radii: [40.0]
    idle: guard
    keep_bonus: 0.5
    makespan_weight: 0.0
    near_dist: 40.0
    slack_cap: 16.0
    strike_dist: 12.0
  - approach_speeds: [9.0, 12.0]
    avoid_dist: 4.0
    guidance: zem
    hold_radii: []
    idle: guard
    makespan_weight: 0.0
    near_dist: 40.0
    slack_cap: 8.0
    strike_dist: 22.0
  - hold_radii: [20.0, 35.0, 50.0, 65.0]
    keep_bonus: 0.5
    makespan_weight: 0.0
    near_dist: 15.0
    slack_cap: 8.0
    total_weight: 0.05
