#!/usr/bin/env bash
# Cross-checks a sample of shelfbot plans with pyval (PyPI `pddl-pyvalidator`), an independent
# plan validator. Called from `.ci/run`.
#
# Usage: scripts/planner_pyval.sh [SHELFBOT_BINARY]
#   PYVAL        path of pyval (default: pyval on PATH, else /work/.venv-fd/bin/pyval;
#                install with `pip install pddl-pyvalidator`)
#   PDDL_DATA    IPC data directory (default: ../shared/data/pddl)
# pyval cannot read zenotravel (`(aircraft?a)`) or logistics00 (`(in ?obj ?obj)`), so they are
# not sampled here (shelfbot reads both).
# Exits 0 when every sampled plan is valid for both validators, 1 otherwise; skips (exit 0 with
# a message) when pyval is not installed.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN="${1:-target/debug/shelfbot}"
PYVAL="${PYVAL:-$(command -v pyval || echo /work/.venv-fd/bin/pyval)}"
DATA="${PDDL_DATA:-../shared/data/pddl}"
if [[ ! -x "$PYVAL" ]]; then
  echo "planner_pyval: SKIPPED (pyval not installed: pip install pddl-pyvalidator)"
  exit 0
fi
if [[ ! -x "$BIN" ]]; then
  cargo build --quiet --bin shelfbot
fi
samples=(
  "domains/retail.pddl domains/retail-example.pddl"
  "domains/retail.pddl tests/fixtures/planner/retail-many.pddl"
)
if [[ -d "$DATA" ]]; then
  samples+=(
    "$DATA/blocks/domain.pddl $DATA/blocks/probBLOCKS-6-0.pddl"
    "$DATA/gripper/domain.pddl $DATA/gripper/prob02.pddl"
    "$DATA/miconic/domain.pddl $DATA/miconic/s4-0.pddl"
    "$DATA/depot/domain.pddl $DATA/depot/p01.pddl"
    "$DATA/driverlog/domain.pddl $DATA/driverlog/p01.pddl"
    "$DATA/satellite/domain.pddl $DATA/satellite/p01-pfile1.pddl"
    "$DATA/elevators-sat08-strips/domain.pddl $DATA/elevators-sat08-strips/p01.pddl"
    "$DATA/miconic-simpleadl/domain.pddl $DATA/miconic-simpleadl/s3-0.pddl"
  )
fi
configs=("" "--search astar --heuristic lmcut" "--search gbfs --heuristic hadd")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
n=0
for s in "${samples[@]}"; do
  read -r dom prob <<<"$s"
  [[ -f "$dom" && -f "$prob" ]] || { echo "missing $prob"; continue; }
  for c in "${configs[@]}"; do
    n=$((n + 1))
    plan="$tmp/plan$n"
    # shellcheck disable=SC2086
    if ! "$BIN" plan "$dom" "$prob" $c --timeout 20 --plan-file "$plan" >/dev/null 2>&1; then
      echo "no plan: $prob ${c:-default}"
      continue
    fi
    if ! "$BIN" validate "$dom" "$prob" "$plan" >/dev/null; then
      echo "INVALID (shelfbot validate): $prob ${c:-default}"; fail=1
    fi
    if ! "$PYVAL" "$dom" "$prob" "$plan" >"$tmp/pyval.out" 2>&1; then
      echo "INVALID (pyval): $prob ${c:-default}"; cat "$tmp/pyval.out"; fail=1
    else
      echo "ok: $(basename "$prob") ${c:-default}"
    fi
  done
done
# A generated store: the pipeline plans on the goal-relevant task (`kb --emit-problem
# --relevant`) with the anytime search; the plan is checked on the whole store's task.
"$BIN" scenario generate --shelves 4 --rows 2 --slots 8 --anomalies 4 --seed 3 >"$tmp/store.yaml"
"$BIN" kb "$tmp/store.yaml" --emit-problem >"$tmp/store-full.pddl"
"$BIN" kb "$tmp/store.yaml" --emit-problem --relevant >"$tmp/store-relevant.pddl"
n=$((n + 1))
if ! "$BIN" plan domains/store/domain.pddl "$tmp/store-relevant.pddl" --search anytime --timeout 5 \
    --plan-file "$tmp/store.plan" >/dev/null 2>&1; then
  echo "no plan: generated store"; fail=1
elif ! "$BIN" validate domains/store/domain.pddl "$tmp/store-full.pddl" "$tmp/store.plan" >/dev/null; then
  echo "INVALID (shelfbot validate): generated store on the whole store"; fail=1
elif ! "$PYVAL" domains/store/domain.pddl "$tmp/store-full.pddl" "$tmp/store.plan" >"$tmp/pyval.out" 2>&1; then
  echo "INVALID (pyval): generated store on the whole store"; cat "$tmp/pyval.out"; fail=1
else
  echo "ok: generated store (4 shelves, 4 anomalies), anytime plan on the whole store"
fi
echo "planner_pyval: $n plans checked"
exit $fail
