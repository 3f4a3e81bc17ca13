#!/usr/bin/env bash
# Acceptance test of `shelfbot mock-ur` against the real ur_rtde 1.6.5 Python client.
# Creates its own venv (removed at the end), installs ur-rtde==1.6.5 (a binary wheel), starts
# `shelfbot mock-ur` on loopback, runs tests/python/test_ur_rtde.py and cleans up.
# ur_rtde hard-codes ports 30004/29999/30003, so the mock runs on its default ports: the script
# fails early if they are taken. Usage: scripts/drivers_python_test.sh [path/to/shelfbot]
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BIN=${1:-${SHELFBOT_BIN:-}}
PY=${PYTHON:-python3}
if [ -z "$BIN" ]; then
  (cd "$ROOT" && cargo build --quiet --bin shelfbot)
  BIN="$ROOT/target/debug/shelfbot"
fi
WORK=$(mktemp -d "${TMPDIR:-/tmp}/shelfbot-ur-rtde.XXXXXX")
MOCK_PID=""
cleanup() {
  if [ -n "$MOCK_PID" ]; then kill "$MOCK_PID" 2>/dev/null || true; wait "$MOCK_PID" 2>/dev/null || true; fi
  rm -rf "$WORK"
}
trap cleanup EXIT

for port in 30004 29999 30001 30002 30003; do
  if "$PY" -c "import socket,sys; s=socket.socket(); sys.exit(0 if s.connect_ex(('127.0.0.1',$port)) else 1)"; then :; else
    echo "drivers_python_test: port $port is in use; stop whatever listens there" >&2; exit 1
  fi
done

echo "drivers_python_test: venv + ur-rtde==1.6.5"
"$PY" -m venv "$WORK/venv"
"$WORK/venv/bin/pip" install --quiet --disable-pip-version-check ur-rtde==1.6.5

"$BIN" mock-ur --host 127.0.0.1 >"$WORK/mock-ur.log" 2>&1 &
MOCK_PID=$!
for _ in $(seq 1 100); do
  if "$PY" -c "import socket,sys; s=socket.socket(); sys.exit(s.connect_ex(('127.0.0.1',30004)))"; then break; fi
  sleep 0.1
done
status=0
timeout 120 "$WORK/venv/bin/python" "$ROOT/tests/python/test_ur_rtde.py" || status=$?
if [ "$status" != 0 ]; then
  echo "drivers_python_test: FAILED ($status); mock-ur log:" >&2
  tail -n 50 "$WORK/mock-ur.log" >&2 || true
fi
exit "$status"
