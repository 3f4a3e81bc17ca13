#!/usr/bin/env bash
# Runs every scenario in scenarios/ with BIN on the in-process mock and over RTDE (against a
# `BIN mock-ur` started here) and keeps each report.json under OUT/{mock,rtde}/<scenario>/.
# Compare two such folders with scripts/compare_reports.py (a refactor must leave them equal).
#
# usage: [PORT=31004] [ONLY=mock|rtde] scripts/scenario_reports.sh BIN OUT
set -u
BIN=$(realpath "$1"); OUT=$2; mkdir -p "$OUT"
cd "$(dirname "$0")/.."
PORT=${PORT:-31004}; ONLY=${ONLY:-}
if [ "$ONLY" != rtde ]; then
  for s in scenarios/*.yaml; do
    n=$(basename "$s" .yaml)
    "$BIN" run "$s" --out "$OUT/mock/$n" >"$OUT/mock-$n.log" 2>&1; echo "mock $n exit $?"
  done
fi
[ "$ONLY" = mock ] && exit 0
# dashboard and script ports keep their offsets from the RTDE port (29999 / 30001-30003)
"$BIN" mock-ur --rtde-port "$PORT" --dashboard-port $((PORT - 5)) --script-port $((PORT - 3)) \
  >"$OUT/mockur.log" 2>&1 &
MOCK=$!
trap 'kill $MOCK 2>/dev/null' EXIT
sleep 2
for s in scenarios/*.yaml; do
  n=$(basename "$s" .yaml)
  timeout 300 "$BIN" run "$s" --out "$OUT/rtde/$n" --driver "rtde://127.0.0.1:$PORT" \
    >"$OUT/rtde-$n.log" 2>&1; echo "rtde $n exit $?"
done
