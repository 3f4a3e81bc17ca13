#!/usr/bin/env bash
# The multi-robot planning task the fleet's auction was measured against (docs/fleet.md,
# "Splitting the goals"): the store's goal-relevant PDDL problem with N robots at the first
# robot's start, planned as one task by shelfbot's planner; prints each robot's share of the
# plan's cost (the domain's units, 0.02 s each) and the plan's makespan if the robots'
# actions ran in parallel without waiting for each other.
# usage: scripts/fleet_joint_plan.sh STORE.yaml N [SEARCH] [TIMEOUT_S]
set -euo pipefail
store=$1; n=$2; search=${3:-lazy-gbfs}; timeout=${4:-60}
bin=${SHELFBOT:-target/debug/shelfbot}
dir=$(mktemp -d)
"$bin" kb "$store" --emit-problem --relevant > "$dir/one.pddl"
python3 - "$dir/one.pddl" "$n" > "$dir/joint.pddl" <<'PY'
import sys
s = open(sys.argv[1]).read()
n = int(sys.argv[2])
extra = [f"bot{k}" for k in range(2, n + 1)]
s = s.replace("bot1 - robot", " ".join(["bot1"] + extra) + " - robot", 1)
s = s.replace("    (hand-empty bot1)\n", "".join(f"    (hand-empty {r})\n" for r in ["bot1"] + extra), 1)
s = s.replace("    (robot-at bot1 bot1-start)\n",
              "".join(f"    (robot-at {r} bot1-start)\n" for r in ["bot1"] + extra), 1)
print(s)
PY
/usr/bin/time -f "planner wall %e s, peak %M KB" "$bin" plan domains/store/domain.pddl "$dir/joint.pddl" \
  --search "$search" --timeout "$timeout" --plan-file "$dir/plan" | grep -E "^; (found by|improvements|optimal)" || true
python3 - "$dir/joint.pddl" "$dir/plan" <<'PY'
import re, sys
dist = {(a, b): int(c) for a, b, c in re.findall(r"\(= \(distance (\S+) (\S+)\) (\d+)\)", open(sys.argv[1]).read())}
def cost(a):
    t = a.strip("()").split()
    if t[0] == "move":
        return dist.get((t[2], t[3]), 0)
    return 300 if t[0] in ("pick-up", "put-down") else 450
per = {}
acts = [l.strip() for l in open(sys.argv[2]) if l.startswith("(")]
for a in acts:
    r = a.strip("()").split()[1]
    per[r] = per.get(r, 0) + cost(a)
total = sum(per.values())
print(f"{len(acts)} actions, total cost {total} ({total * 0.02:.1f} s)")
for r, c in sorted(per.items()):
    print(f"  {r}: {c} ({c * 0.02:.1f} s)")
print(f"parallel makespan {max(per.values()) * 0.02:.1f} s = {max(per.values()) / total:.2f} of the plan's total")
PY
rm -rf "$dir"
