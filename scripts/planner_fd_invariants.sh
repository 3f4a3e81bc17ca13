#!/usr/bin/env bash
# Fast Downward's lama-first with and without its invariant synthesis (mutex groups, so
# multi-valued variables) on a list of problems: what the finite-domain translation buys FD
# (issue 20; docs/benchmarks.md). One JSON line per problem and mode on stdout.
#
# Usage: scripts/planner_fd_invariants.sh LIST [TIMEOUT]
#   LIST  lines "DOMAIN_FILE PROBLEM_FILE";  FD, FD_PYTHON as for scripts/planner_bench.py
set -uo pipefail
LIST=$1; T=${2:-30}
FD=${FD:?set FD to fast-downward.py}; FDPY=${FD_PYTHON:-python3}
while read -r dom prob; do
  for mode in inv noinv; do
    t=$(mktemp -d)
    extra=()
    [[ $mode == noinv ]] && extra=(--translate-options --invariant-generation-max-candidates 0 --search-options)
    s0=$(date +%s.%N)
    (cd "$t" && timeout $((T + 10)) "$FDPY" "$FD" --overall-time-limit "${T}s" --alias lama-first "$dom" "$prob" "${extra[@]}" > log 2>&1); rc=$?
    s1=$(date +%s.%N)
    g() { grep -ho "$1 [0-9]*" "$t/log" | tail -1 | awk '{print $NF}'; }
    printf '{"problem": "%s", "mode": "%s", "rc": %d, "wall": %.3f, "expanded": "%s", "vars": "%s", "facts": "%s"}\n' \
      "$prob" "$mode" "$rc" "$(echo "$s1 - $s0" | bc)" "$(g 'Expanded')" "$(g 'Translator variables:')" "$(g 'Translator facts:')"
    rm -rf "$t"
  done
done < "$LIST"
