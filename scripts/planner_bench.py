#!/usr/bin/env python3
"""shelfbot's planner beside Fast Downward: per-problem times, ratios, coverage, expansion rates
and parser throughput, printed as Markdown tables (the source of docs/benchmarks.md, Planner).

    cargo build --release --bin planner-bench
    python3 scripts/planner_bench.py [--timeout 60] [--suite full|quick|all] [--out FILE]
        [--bin PATH] [--skip-optimal] [--skip-extra]

Fast Downward (GPL) is only run as an external peer: `pip install up-fast-downward` in
/work/.venv-fd (or set FD=/path/fast-downward.py and FD_PYTHON). Times are wall-clock seconds of
one process per problem, on the same machine, run one after the other.
"""
import argparse, glob, json, os, re, statistics, subprocess, sys, tempfile, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.environ.get("PDDL_DATA", os.path.join(ROOT, "..", "shared", "data", "pddl"))
FD = os.environ.get("FD") or (glob.glob("/work/.venv-fd/lib/python3*/site-packages/up_fast_downward/downward/fast-downward.py") or [""])[0]
FD_PY = os.environ.get("FD_PYTHON", "/work/.venv-fd/bin/python")

FULL = {
    "blocks": ["probBLOCKS-8-0", "probBLOCKS-12-0", "probBLOCKS-15-0", "probBLOCKS-17-0"],
    "gripper": ["prob05", "prob10", "prob15", "prob20"],
    "logistics00": ["probLOGISTICS-8-0", "probLOGISTICS-10-0", "probLOGISTICS-12-0", "probLOGISTICS-15-1"],
    "miconic": ["s10-0", "s15-0", "s20-0", "s30-0"],
    "depot": ["p03", "p05", "p07", "p10"],
    "driverlog": ["p05", "p08", "p10", "p13"],
    "satellite": ["p05-pfile5", "p10-pfile10", "p15-pfile15", "p20-pfile20"],
    "rovers": ["p05", "p10", "p20", "p30"],
    "zenotravel": ["p05", "p08", "p10", "p13"],
    "elevators-sat08-strips": ["p05", "p10", "p15", "p20"],
}
QUICK = {k: v[:2] for k, v in FULL.items()}
# ADL / derived-predicate problems outside the acceptance list (the default used to time out)
EXTRA = {
    "assembly": ["prob01", "prob05", "prob10"],
    "optical-telegraphs": ["p01-opt2", "p02-opt3"],
    "schedule": ["probschedule-10-0", "probschedule-20-0"],
    "psr-small": ["p20-s34-n3-l2-f50"],
    "miconic-fulladl": ["f10-0", "f20-0"],
    "airport-adl": ["p05-airport2-p1", "p10-airport3-p1"],
}
OPTIMAL = [("gripper", "prob04"), ("blocks", "probBLOCKS-7-0"), ("logistics00", "probLOGISTICS-6-0"), ("miconic", "s7-0")]
# larger LM-cut problems (blind search would run out of time or memory on them); the last
# three are the ones issue 3 quotes Fast Downward's rates for (seconds of search each)
OPTIMAL_LMCUT = [("miconic", "s9-0"), ("logistics00", "probLOGISTICS-7-0"), ("depot", "p01"),
                 ("gripper", "prob05"), ("blocks", "probBLOCKS-10-0"), ("logistics00", "probLOGISTICS-10-0")]


def run(cmd, timeout):
    t = time.time()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        return r.returncode, r.stdout + r.stderr, time.time() - t
    except subprocess.TimeoutExpired as e:
        out = (e.stdout or b"")
        return None, out.decode() if isinstance(out, bytes) else out, time.time() - t


def ours(binary, config, dom, prob, timeout):
    code, out, wall = run([binary, "--config", config, "--timeout", str(timeout), dom, prob], timeout + 30)
    for line in out.splitlines():
        if line.startswith("{"):
            j = json.loads(line)
            j["wall_s"] = wall
            return j
    return {"outcome": "crash" if code is not None else "timeout", "wall_s": wall}


def fd(args, dom, prob, timeout):
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [FD_PY, FD, "--overall-time-limit", f"{timeout}s", "--plan-file", os.path.join(tmp, "plan")]
        cmd += args[:1] if args[0].startswith("--alias") else []
        cmd += [args[1]] if args[0] == "--alias" else []
        cmd += [dom, prob]
        if args[0] == "--search":
            cmd += ["--search", args[1]]
        code, out, wall = run(cmd, timeout + 30)
    exp = re.findall(r"Expanded (\d+) state", out)
    st = re.findall(r"Search time: ([\d.]+)s", out)
    cost = re.findall(r"Plan cost: (\d+)", out)
    return {"solved": code == 0 and bool(cost), "wall_s": wall, "expanded": int(exp[-1]) if exp else 0,
            "search_s": float(st[-1]) if st else 0.0, "cost": int(cost[-1]) if cost else None}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "planner-bench"))
    ap.add_argument("--timeout", type=int, default=60)
    ap.add_argument("--suite", default="full")
    ap.add_argument("--out")
    ap.add_argument("--skip-optimal", action="store_true")
    ap.add_argument("--skip-extra", action="store_true")
    ap.add_argument("--only-rates", action="store_true", help="only the expansion-rate table (and the parser)")
    ap.add_argument("--rates-timeout", type=int, default=180, help="limit per run of the rate table")
    ap.add_argument("--domains", help="comma-separated subset of the suite's domains")
    a = ap.parse_args()
    if a.suite == "all":
        # every problem of the acceptance domains (coverage run; use a shorter --timeout)
        suite = {d: sorted(os.path.basename(f)[:-5] for f in glob.glob(os.path.join(DATA, d, "*.pddl"))
                           if "domain" not in os.path.basename(f)) for d in FULL}
    else:
        suite = FULL if a.suite == "full" else QUICK
    if a.domains:
        keep = a.domains.split(",")
        suite = {d: v for d, v in suite.items() if d in keep}
    if a.only_rates:
        suite, a.skip_extra = {}, True
    lines = []
    p = lambda s="": (print(s, flush=True), lines.append(s))
    p(f"Satisficing: shelfbot default (lazy greedy alternating hFF and the landmark count, preferred operators) vs Fast Downward lama-first, {a.timeout} s per problem, wall-clock seconds.")
    p()
    p("| domain | problem | shelfbot s | cost | FD lama-first s | cost | ratio |")
    p("|---|---|---:|---:|---:|---:|---:|")
    cover = {}
    ratios = []
    ours_times, fd_times = [], []
    for dom, probs in suite.items():
        for pr in probs:
            df = os.path.join(DATA, dom, "domain.pddl")
            pf = os.path.join(DATA, dom, pr + ".pddl")
            o = ours(a.bin, "default", df, pf, a.timeout)
            f = fd(["--alias", "lama-first"], df, pf, a.timeout)
            os_ = o.get("outcome") == "solved" and o.get("valid", False)
            c = cover.setdefault(dom, [0, 0, 0])
            c[0] += 1
            c[1] += int(os_)
            c[2] += int(f["solved"])
            ot = o["wall_s"] if os_ else None
            ft = f["wall_s"] if f["solved"] else None
            if ot is not None and ft is not None:
                ratios.append(ot / ft)
                ours_times.append(ot)
                fd_times.append(ft)
            fmt = lambda t: f"{t:.2f}" if t is not None else "—"
            ratio = f"{ot / ft:.2f}" if ot is not None and ft is not None else "—"
            p(f"| {dom} | {pr} | {fmt(ot)} | {o.get('cost', '—') if os_ else '—'} | {fmt(ft)} | {f['cost'] if f['solved'] else '—'} | {ratio} |")
    if not a.skip_extra:
        p()
        p("Other IPC domains (ADL, derived predicates; not in the acceptance list):")
        p()
        p("| domain | problem | shelfbot s | cost | FD lama-first s | cost | ratio |")
        p("|---|---|---:|---:|---:|---:|---:|")
        for dom, probs in EXTRA.items():
            for pr in probs:
                df = os.path.join(DATA, dom, "domain.pddl")
                if not os.path.exists(df):
                    df = os.path.join(DATA, dom, pr.split("-")[0] + "-domain.pddl")
                pf = os.path.join(DATA, dom, pr + ".pddl")
                if not os.path.exists(pf) or not os.path.exists(df):
                    continue
                o = ours(a.bin, "default", df, pf, a.timeout)
                f = fd(["--alias", "lama-first"], df, pf, a.timeout)
                os_ = o.get("outcome") == "solved" and o.get("valid", False)
                ot = o["wall_s"] if os_ else None
                ft = f["wall_s"] if f["solved"] else None
                fmt = lambda t: f"{t:.2f}" if t is not None else "—"
                ratio = f"{ot / ft:.2f}" if ot is not None and ft is not None else "—"
                p(f"| {dom} | {pr} | {fmt(ot)} | {o.get('cost', '—') if os_ else '—'} | {fmt(ft)} | {f['cost'] if f['solved'] else '—'} | {ratio} |")
    p()
    p("| domain | problems | solved by shelfbot | solved by lama-first |")
    p("|---|---:|---:|---:|")
    for dom, (n, s, fs) in cover.items():
        p(f"| {dom} | {n} | {s} | {fs} |")
    tot = [sum(c[i] for c in cover.values()) for i in range(3)]
    p(f"| **total** | {tot[0]} | {tot[1]} | {tot[2]} |")
    p()
    if ratios:
        p(f"Median time on problems both solve: shelfbot {statistics.median(ours_times):.2f} s, lama-first {statistics.median(fd_times):.2f} s; median per-problem ratio {statistics.median(ratios):.2f}.")
    p()
    if not a.skip_optimal:
        p("Expansion rates (A*, search time only; FD's `Search time`):")
        p()
        p("| problem | config | shelfbot expanded | shelfbot exp/s | FD expanded | FD exp/s | ratio |")
        p("|---|---|---:|---:|---:|---:|---:|")
        runs = [(d, p_, c) for d, p_ in OPTIMAL for c in [("astar-blind", "astar(blind())"), ("astar-lmcut", "astar(lmcut())")]]
        runs += [(d, p_, ("astar-lmcut", "astar(lmcut())")) for d, p_ in OPTIMAL_LMCUT]
        for dom, pr, (cfg, fdsearch) in runs:
            df = os.path.join(DATA, dom, "domain.pddl")
            pf = os.path.join(DATA, dom, pr + ".pddl")
            o = ours(a.bin, cfg, df, pf, a.rates_timeout)
            f = fd(["--search", fdsearch], df, pf, a.rates_timeout)
            ors = o.get("expansions_per_s", 0)
            frs = f["expanded"] / f["search_s"] if f["search_s"] > 0 else 0
            r = f"{ors / frs:.2f}" if frs else "—"
            p(f"| {dom}/{pr} | {cfg} | {o.get('expanded', '—')} | {ors:.0f} | {f['expanded']} | {frs:.0f} | {r} |")
        p()
    code, out, _ = run([a.bin, "--parse", DATA], 600)
    p(f"Parser throughput over every IPC file: `{out.strip()}`")
    if a.out:
        with open(a.out, "w") as fh:
            fh.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
