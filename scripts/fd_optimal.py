#!/usr/bin/env python3
"""Produces tests/fixtures/planner/fd_optimal.json: Fast Downward's optimal plan costs
(A* + LM-cut) on the small instances of the optimal-cost agreement test.

Fast Downward is used only as an external peer (GPL): install it with
    python3 -m venv /work/.venv-fd && /work/.venv-fd/bin/pip install up-fast-downward
and run
    /work/.venv-fd/bin/python scripts/fd_optimal.py [DATA_DIR]
"""
import json, os, re, subprocess, sys, tempfile, glob

DATA = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "pddl")
FD = os.environ.get("FD", glob.glob("/work/.venv-fd/lib/python3*/site-packages/up_fast_downward/downward/fast-downward.py")[0])
PY = os.environ.get("FD_PYTHON", "/work/.venv-fd/bin/python")

def instances():
    out = []
    for n in (4, 5, 6):
        for k in range(3):
            out.append(("blocks", "domain.pddl", f"probBLOCKS-{n}-{k}.pddl"))
    for k in (1, 2, 3):
        out.append(("gripper", "domain.pddl", f"prob0{k}.pddl"))
    for k in range(3):
        out.append(("logistics00", "domain.pddl", f"probLOGISTICS-4-{k}.pddl"))
    for s in range(1, 6):
        for k in range(5):
            out.append(("miconic", "domain.pddl", f"s{s}-{k}.pddl"))
    psr = os.path.join(DATA, "psr-small")
    for i in range(1, 11):
        prob = [f for f in sorted(os.listdir(psr)) if f.startswith(f"p{i:02d}-s")][0]
        out.append(("psr-small", f"p{i:02d}-domain.pddl", prob))
    return out

def main():
    result = {}
    for dom, dfile, pfile in instances():
        d = os.path.join(DATA, dom, dfile)
        p = os.path.join(DATA, dom, pfile)
        with tempfile.TemporaryDirectory() as tmp:
            r = subprocess.run([PY, FD, "--plan-file", os.path.join(tmp, "plan"), d, p,
                                "--search", "astar(lmcut())"],
                               cwd=tmp, capture_output=True, text=True, timeout=600)
        m = re.search(r"Plan cost: (\d+)", r.stdout)
        if not m:
            print(f"{dom}/{pfile}: no plan (exit {r.returncode})", file=sys.stderr)
            continue
        key = f"{dom}/{pfile}"
        result[key] = {"domain": f"{dom}/{dfile}", "cost": int(m.group(1))}
        print(key, m.group(1), file=sys.stderr)
    out = os.path.join(os.path.dirname(__file__), "..", "tests", "fixtures", "planner", "fd_optimal.json")
    with open(out, "w") as f:
        json.dump({"producer": "scripts/fd_optimal.py: Fast Downward (up-fast-downward) --search astar(lmcut())",
                   "instances": result}, f, indent=1, sort_keys=True)
        f.write("\n")

if __name__ == "__main__":
    main()
