#!/usr/bin/env bash
# The paper's Figs. 4-9 from the Table 4 sweeps (results/table4-sweeps.sh), into
# results/figures/. A few seconds each; run it again whenever the sweeps have grown.
#
#   results/figures.sh
set -euo pipefail
cd "$(dirname "$0")/.."
f=results/figures
mkdir -p $f
x=(--x wall_time,env_steps --smooth 1)
# finished SWEEP PREFIX: the finished learned runs whose names start with PREFIX (a case,
# or case-method-variant), those with a held-out result
finished() { for r in results/$1/runs/$2*-s[0-9]; do if [ -e "$r/result.json" ]; then echo "$r"; fi; done; }
for case in 2v3 3v5; do
    n=$([ $case = 2v3 ] && echo 4 || echo 5)
    # Figs. 4-5 (MRPM-I): reward, fitness and test SR of every learner, mean ± std over seeds
    mrpm plot $(finished compare-55min $case) --by method "${x[@]}" --out $f/fig$n-$case-methods.png
    # Figs. 6-7 (MRPM-II): the same for MRPM's reward variants (the full reward's runs are
    # the compare sweep's), against generations, the ablation's budget, and env steps
    runs=$(finished ablate-$case-*gen $case)
    if [ -n "$runs" ]; then
        mrpm plot $(finished compare-55min $case-mrpm-full) $runs --by variant \
            --x generation,env_steps --smooth 1 --out $f/fig$((n + 2))-$case-rewards.png
    fi
done
# Figs. 8-9: one held-out 3v5 episode (evaluation episode 0) played by seed 0 of each
# learner, with `assign` beside them; then by each reward variant
methods=()
for m in mrpm mrpm-we maddpg de mappo ippo; do
    run=results/compare-55min/runs/3v5-$m-full-s0
    if [ -e "$run/result.json" ]; then methods+=("$run"); fi
done
mrpm replay "${methods[@]}" --baseline assign --episode 0 --out $f/fig8-3v5-methods.png
variants=()
for v in full ur uc u; do
    run=results/$([ $v = full ] && echo compare-55min || echo ablate-3v5-150gen)/runs/3v5-mrpm-$v-s0
    if [ -e "$run/result.json" ]; then variants+=("$run"); fi
done
if [ ${#variants[@]} -gt 1 ]; then
    mrpm replay "${variants[@]}" --episode 0 --out $f/fig9-3v5-rewards.png
fi
