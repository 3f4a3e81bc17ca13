#!/usr/bin/env bash
# Runs the planner on held-out domains (not in the repository) beside Fast Downward's
# lama-first: per problem `shelfbot check`, `planner-bench --config CONFIG --plan-file`,
# `shelfbot validate` of the plan, and lama-first with the same time limit; one JSON line per
# problem in OUT/results.jsonl (issue 20; docs/benchmarks.md).
#
# Usage: scripts/planner_heldout.sh HELDOUT_DIR OUT [CONFIG] [TIMEOUT]
#   HELDOUT_DIR  one folder per domain: domain.pddl and problem files *.pddl
#   PLANNER_BENCH, SHELFBOT  binaries (default target/release/planner-bench, target/debug/shelfbot)
#   FD, FD_PYTHON            fast-downward.py and its Python (PyPI up-fast-downward); NOFD=1 skips it
#   DOMS, FILTER             only these domains / problem files matching this regex
set -uo pipefail
H=$1; O=$2; CFG=${3:-default}; T=${4:-30}
BIN=${PLANNER_BENCH:-target/release/planner-bench}
SB=${SHELFBOT:-target/debug/shelfbot}
FD=${FD:-}; FDPY=${FD_PYTHON:-python3}
mkdir -p "$O"; : > "$O/results.jsonl"
for d in ${DOMS:-$(ls "$H")}; do
  for p in $(ls "$H/$d" | grep -v '^domain' | grep '\.pddl$' | grep -E "${FILTER:-.}"); do
    dom=$H/$d/domain.pddl; prob=$H/$d/$p; b=${d}_${p%.pddl}
    "$SB" check "$dom" "$prob" > "$O/$b.check" 2>&1; crc=$?
    plan=$O/$b.plan; rm -f "$plan"
    res=$(timeout $((T + 20)) "$BIN" --config "$CFG" --timeout "$T" --plan-file "$plan" "$dom" "$prob" | grep '^{')
    sv=none
    if [[ -s $plan ]]; then "$SB" validate "$dom" "$prob" "$plan" >/dev/null 2>&1 && sv=ok || sv=INVALID; fi
    fdres='"skip"'
    if [[ -z ${NOFD:-} && -n $FD ]]; then
      t=$(mktemp -d); s0=$(date +%s.%N)
      (cd "$t" && timeout $((T + 10)) "$FDPY" "$FD" --overall-time-limit "${T}s" --plan-file "$t/plan" --alias lama-first "$dom" "$prob" > "$t/log" 2>&1); frc=$?
      s1=$(date +%s.%N)
      fcost=$(grep -ho "Plan cost: [0-9]*" "$t/log" | tail -1 | awk '{print $3}')
      fexp=$(grep -ho "Expanded [0-9]* state" "$t/log" | tail -1 | awk '{print $2}')
      fdres=$(printf '{"rc": %d, "wall": %.3f, "cost": "%s", "expanded": "%s"}' "$frc" "$(echo "$s1 - $s0" | bc)" "$fcost" "$fexp")
      rm -rf "$t"
    fi
    echo "{\"id\": \"$d/${p%.pddl}\", \"check_rc\": $crc, \"shelf\": ${res:-null}, \"validate\": \"$sv\", \"fd\": $fdres}" | tee -a "$O/results.jsonl"
  done
done
