#!/usr/bin/env bash
# The plan-level teams of issue 41 outside the scene they were trained in, beside `assign`
# and `lookahead` on the same episodes: changed intruders (random accelerations; evasion
# gain 1 and 3 for the preset's 2) on both cases, and the 3v5 entity-encoder team on other
# team sizes. 10^4 held-out episodes per cell (evaluation seed 0). Resumable: a finished
# evaluation (its summary NAME.json) is kept. Each NAME is POLICY-CASE-SCENE (POLICY: team2v3
# or team3v5, the team trained on that case, or a baseline); results/scenes.py reads the
# summaries and success bits into table4.json and docs/results.md ("Other scenes").
#
#   nohup nice -n 5 results/scenes.sh > runs/scenes.log 2>&1 &
set -euo pipefail
cd "$(dirname "$0")/.."

out=results/scenes
n=10000
team_2v3=results/plan-2v3/runs/2v3-mappo-full-s1  # the 2v3 recipe (MLP: plays 2v3 only)
team_3v5=results/plan-trials/3v5-plan-P-s0         # 3v5 DAgger, entity encoder (any case)

# one NAME ARGS...: one evaluation into $out/NAME, its --json summary kept in $out/NAME.json
one() {
    local name=$1; shift
    [ -s "$out/$name.json" ] && return 0
    mkdir -p "$out"
    mrpm evaluate "$@" --episodes $n --threads 1 --json -q --out "$out/$name" > "$out/$name.json.part"
    mv "$out/$name.json.part" "$out/$name.json"
}

declare -A scene=([base]="" [random]="--set scene.intruders=random"
                  [gain1]="--set scene.evasion_gain=1" [gain3]="--set scene.evasion_gain=3")
for case in 2v3 3v5; do
    team=team_$case
    for s in base random gain1 gain3; do
        # shellcheck disable=SC2086  # the scene's --set words
        one "team$case-$case-$s" "${!team}" ${scene[$s]}
        one "assign-$case-$s" --baseline assign --case $case ${scene[$s]}
        one "lookahead-$case-$s" --baseline lookahead --case $case ${scene[$s]}
    done
done
for case in 2v3 3v3 2v4 4v7; do
    one "team3v5-$case-base" "$team_3v5" --case $case
    [ $case = 4v7 ] || one "assign-$case-base" --baseline assign --case $case  # assign refuses 4v7
done
python results/table4.py
