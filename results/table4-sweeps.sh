#!/usr/bin/env bash
# Every command behind results/table4.json, results/transfer-2v3/ and docs/results.md, in
# the order they were run. Every step is resumable: run this script again after any
# interruption; finished evaluations are kept, and each sweep reuses its finished jobs and
# resumes the others from their last checkpoint.
#
#   nohup results/table4-sweeps.sh > runs/table4-sweeps.log 2>&1 &
#
# Two processes at a time, one torch thread each (the 2-core machine the results were made on).
set -euo pipefail
cd "$(dirname "$0")/.."

# evaluate OUT.json ARGS...: one held-out evaluation, its --json summary kept in OUT.json
evaluate() {
    local out=$1; shift
    [ -s "$out" ] && return 0
    mkdir -p "$(dirname "$out")"
    mrpm evaluate "$@" --episodes 100000 --threads 1 --json -q > "$out.part" && mv "$out.part" "$out"
}
export -f evaluate

# prune SWEEP: a finished run needs only best_team.pt and its records, not its checkpoints
# (replay buffers of 1.4-3 GB): drop those, or three seeds of every method fill the disk
prune() {
    for run in "$1"/runs/*/; do
        if [ -e "$run/result.json" ]; then rm -rf "$run/checkpoints"; fi
    done
}

# 1. Beyond the paper: the entity-encoder team trained on 2v3 plays other team sizes, with
#    `assign` beside it; and a committed MRPM run re-evaluated (it must give its count).
team=results/scaling-2v3-entity/runs/2v3-mrpm-full-s0
t=results/transfer-2v3
printf '%s\n' \
    "$t/entity-3v5.json $team --case 3v5 --out $t/entity-3v5" \
    "$t/entity-3v3.json $team --case 3v3 --out $t/entity-3v3" \
    "$t/entity-2v4.json $team --case 2v4 --out $t/entity-2v4" \
    "$t/assign-3v3.json --baseline assign --case 3v3 --out $t/assign-3v3" \
    "$t/assign-2v4.json --baseline assign --case 2v4 --out $t/assign-2v4" \
    "runs/reevaluate-2v3-mrpm-full-s0.json results/compare-55min/runs/2v3-mrpm-full-s0" \
    | xargs -P 2 -L 1 bash -c 'evaluate "$@"' _
python - <<'EOF'
import json
now = json.load(open("runs/reevaluate-2v3-mrpm-full-s0.json"))
a = now["successes"]
b = json.load(open("results/compare-55min/runs/2v3-mrpm-full-s0/result.json"))["eval"]["successes"]
print(f"re-evaluated 2v3-mrpm-full-s0 on {now['platform']}: {a} successes, committed {b}: "
      + ("the same" if a == b else "DIFFERENT (exact only on the platform that made it: "
                                   "results/README.md)"))
EOF

common=(--case 2v3 --case 3v5 --seeds 3 --jobs 2 --threads 1 -q)
# 2. MRPM's three seeds first: they decide whether the scaling targets hold.
mrpm compare --methods mrpm,assign "${common[@]}" --out results/compare-55min
prune results/compare-55min
# 3. Table 4: every method, three seeds each.
mrpm compare --methods mrpm,mrpm-we,maddpg,de,mappo,ippo,assign,greedy "${common[@]}" \
    --out results/compare-55min
prune results/compare-55min
# 4. The reward ablation (u, ur, uc; the full reward's runs are MRPM's from step 3). Its
#    budget is generations, not minutes: as many as the full-reward runs had in their 55
#    minutes (their last test: 190, 210, 220 on 2v3, 160, 150, 150 on 3v5; the means,
#    rounded to a test), so that a variant gets the full reward's compute on whatever
#    machine it runs (machines here have differed by up to 2x in generations per minute).
for spec in 2v3:210 3v5:150; do
    case=${spec%:*} gens=${spec#*:}
    mrpm ablate --case $case --rewards u,ur,uc --seeds 3 --jobs 2 --threads 1 -q \
        --set train.generations=$gens --set train.max_minutes=0 --out results/ablate-$case-${gens}gen
    prune results/ablate-$case-${gens}gen
done

# 5. The ceiling: lookahead (presets/scripted/, chosen on training episodes by
#    benchmarks/cover.py) on both cases; and assign again where its per-case default changed
#    (2v3), so Table 4's assign rows play the current defaults.
mrpm compare --case 2v3 --case 3v5 --methods lookahead --seeds 1 --jobs 2 --threads 1 -q \
    --out results/ceiling
mrpm compare --case 2v3 --methods assign --seeds 1 --jobs 1 --threads 1 -q --out results/assign-tuned

# 6. Beyond Table 4's presets: the recipes, each a sweep of its own with assign on the same
#    episodes (docs/results.md, "Beyond Table 4's presets"). One job at a time beside the
#    other sweep; each runs on across sessions.
#    MRPM seed 0 of the curriculum began as `mrpm train --preset 3v5-curriculum --method
#    mrpm --seed 0 --set train.max_minutes=120 --set train.checkpoint_every=5` and was moved
#    into the sweep at generation 318, where the sweep resumed it (the same config).
mrpm compare --case 3v5 --preset 3v5-curriculum --methods mrpm,mrpm-we,maddpg,assign --seeds 3 \
    --jobs 1 --threads 1 -q --set train.checkpoint_every=5 --out results/curriculum-3v5
prune results/curriculum-3v5
#    Seed 1's DAgger start began as `mrpm train --preset 2v3-plan --seed 1 --set
#    train.max_minutes=33` (the config its start/ would have) and was moved into the job's
#    start/ when it ended; the sweep trained the rest.
mrpm compare --case 2v3 --preset 2v3-plan-ppo --methods mappo,assign --seeds 3 \
    --jobs 1 --threads 1 -q --out results/plan-2v3
prune results/plan-2v3
python results/table4.py  # table4.json, the docs' tables, and each recipe run's successes.npy
