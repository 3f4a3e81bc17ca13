#!/usr/bin/env python3
"""scripts/compare_reports.py BASE NEW: compare every report.json under BASE/{mock,rtde}/*
(folders written by scripts/scenario_reports.sh) with NEW's, timestamps aside.
On the mock everything but wall-clock fields must match (trace included, to 1e-9);
over RTDE (real time) the plan, the executed actions (status, not timing), failures,
replans, observations, anomalies, corrections and the final store state (expect) must match.
`--tol R`: numbers equal within relative tolerance R (default: to 9 decimals), for a change
that is meant to move floating-point rounding only (e.g. another summation order)."""
import json, sys, os
TIMING = {'translate_ms','search_ms','peak_memory_kb','at_ms','time_ms','stages_ms'}
RT_ONLY = {'ticks','duration_s','trace','detail','interrupted','resumed'}
def strip(v, rt):
    if isinstance(v, dict):
        return {k: strip(x, rt) for k, x in v.items() if k not in TIMING and not (rt and k in RT_ONLY)}
    if isinstance(v, list):
        return [strip(x, rt) for x in v]
    if isinstance(v, float):
        return round(v, 9)
    return v
def diff(a, b, path, out):
    if type(a) != type(b):
        out.append(f"{path}: {a!r} != {b!r}"); return
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b: out.append(f"{path}.{k}: only in {'new' if k in b else 'base'}")
            else: diff(a[k], b[k], f"{path}.{k}", out)
    elif isinstance(a, list):
        if len(a) != len(b): out.append(f"{path}: length {len(a)} != {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)): diff(x, y, f"{path}[{i}]", out)
    elif isinstance(a, float) and TOL and abs(a - b) <= TOL * max(abs(a), abs(b), 1e-12):
        return
    elif a != b:
        out.append(f"{path}: {a!r} != {b!r}")
args = sys.argv[1:]
TOL = 0.0
if '--tol' in args:
    k = args.index('--tol'); TOL = float(args[k + 1]); del args[k:k + 2]
base, new = args[0], args[1]
bad = 0
for drv in ('mock', 'rtde'):
    d = os.path.join(base, drv)
    if not os.path.isdir(d): continue
    for n in sorted(os.listdir(d)):
        rt = drv == 'rtde'
        try:
            a = strip(json.load(open(os.path.join(d, n, 'report.json'))), rt)
            b = strip(json.load(open(os.path.join(new, drv, n, 'report.json'))), rt)
        except Exception as e:
            print(f"{drv}/{n}: {e}"); bad += 1; continue
        if rt: a.pop('driver', None); b.pop('driver', None)
        out = []; diff(a, b, '', out)
        print(f"{drv}/{n}: {'same' if not out else 'DIFFERENT'}")
        for l in out[:15]: print('   ', l)
        bad += bool(out)
print('all same' if not bad else f'{bad} differ'); sys.exit(1 if bad else 0)
