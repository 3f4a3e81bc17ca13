#!/usr/bin/env python3
"""Do thresholds that adapt to the row carry over to GroZi products never seen (issue 15)?

The pipeline's rule flags a row's top item (largest nearest-neighbour distance, `both`
features of `efficientnet-lite0`, Euclidean) when that distance exceeds one global threshold.
This script scores row-adaptive statistics of the same top item on `perception eval --dump`
output, with the tuning protocol of `eval --calibrate-fa 0.05`: the threshold is the
`floor(0.05 n) + 1`-th largest statistic of the tuning dump's `n` clean rows (a second
parameter, where a rule has one, is the grid value with the best tuning success), frozen and
applied to the scored dump. numpy only; it reproduces the Rust figures of `global-nn`.

    # two folders of symbolic links to the even / odd product folders (sorted names)
    shelfbot perception eval --data EVEN --sets 500 --seed 1 --encoders efficientnet-lite0 \\
        --calibration none --dump /tmp/dump-even          # the same for ODD, and for
    # --data ../shared/data/grozi/products [--split train-holdout], Grocery train-holdout / val
    python3 scripts/perception_adaptive.py halves /tmp/dump-even /tmp/dump-odd
    python3 scripts/perception_adaptive.py frozen /tmp/dump-ghold NAME=DUMP ...
"""
import json
import sys

import numpy as np


def load(d):
    """Unit colour ++ unit content (the `both` slice) of every photo, and the sets."""
    meta = json.load(open(f"{d}/sets.json"))
    parts = []
    for p in ("colour", "content"):
        dim = meta["dims"][f"efficientnet-lite0.{p}"]
        x = np.fromfile(f"{d}/efficientnet-lite0.{p}.f32", dtype="<f4").reshape(-1, dim)
        x = x.astype(np.float64)
        n = np.linalg.norm(x, axis=1, keepdims=True)
        parts.append(x / np.where(n > 0, n, 1))
    return np.hstack(parts), meta


def row_features(e):
    """The top item (last maximum, as the Rust rule), its NN distance and the row's spread."""
    n = len(e)
    d = np.sqrt(np.maximum(((e[:, None, :] - e[None, :, :]) ** 2).sum(-1), 0))
    nn = (d + np.diag(np.full(n, np.inf))).min(1)
    top = n - 1 - int(nn[::-1].argmax())
    others = np.delete(nn, top)
    med = np.median(others)
    return {
        "top": top,
        "g": nn[top],
        "med": med,
        "mad": np.median(np.abs(others - med)),
        "pmed": np.median(d[np.triu_indices(n, 1)]),
    }


def features(d):
    """Per variant (`clean`, `other`), arrays of the row features (`hit`: top is the anomaly)."""
    e, meta = load(d)
    out = {}
    for v in ("clean", "other"):
        rows = [row_features(e[s["members"]]) for s in meta[v]]
        f = {k: np.array([r[k] for r in rows]) for k in rows[0]}
        if v == "other":
            f["hit"] = np.array([r["top"] == s["anomaly"] for r, s in zip(rows, meta[v])])
        out[v] = f
    return out


GRID_EXP = [round(0.05 * k, 2) for k in range(1, 21)]
GRID_LIN = [round(0.05 * k, 2) for k in range(1, 31)]
# name -> (statistic of the top item given features f and parameter p, grid of p)
RULES = {
    "global-nn (pipeline)": (lambda f, p: f["g"], [None]),
    "nn / median(others' nn)": (lambda f, p: f["g"] / f["med"], [None]),
    "nn / (median + MAD)": (lambda f, p: f["g"] / (f["med"] + f["mad"]), [None]),
    "(nn - median) / MAD": (lambda f, p: (f["g"] - f["med"]) / np.maximum(f["mad"], 1e-6), [None]),
    "nn / median pairwise": (lambda f, p: f["g"] / f["pmed"], [None]),
    "nn / median(others' nn)^b": (lambda f, p: f["g"] / f["med"] ** p, GRID_EXP),
    "nn / median pairwise^b": (lambda f, p: f["g"] / f["pmed"] ** p, GRID_EXP),
    "nn - a * median(others' nn)": (lambda f, p: f["g"] - p * f["med"], GRID_LIN),
}


def threshold(clean, fa=0.05):
    s = np.sort(clean)[::-1]
    return s[int(fa * len(s) + 1e-9)] * (1 + 1e-9)


def score(F, rule, p, t):
    """Success, false alarms and top-1 (percent) of `rule` at parameter `p`, threshold `t`."""
    succ = np.mean(F["other"]["hit"] & (rule(F["other"], p) > t))
    return 100 * succ, 100 * np.mean(rule(F["clean"], p) > t), 100 * np.mean(F["other"]["hit"])


def tune(F, rule, grid):
    """(in-split success, p, t) with the best in-split success at <= 5 % false alarms."""
    best = None
    for p in grid:
        t = threshold(rule(F["clean"], p))
        s = score(F, rule, p, t)[0]
        if best is None or s > best[0]:
            best = (s, p, t)
    return best


def two_condition(F, tg, r):
    """nn > tg AND nn / median(others' nn) > r: success and false alarms (percent)."""
    c, o = F["clean"], F["other"]
    fa = np.mean((c["g"] > tg) & (c["g"] / c["med"] > r))
    return 100 * np.mean(o["hit"] & (o["g"] > tg) & (o["g"] / o["med"] > r)), 100 * fa


def tune_two_condition(F):
    """For each ratio r, the smallest tg with <= 5 % false alarms; the best in-split pair."""
    g, ratio = F["clean"]["g"], F["clean"]["g"] / F["clean"]["med"]
    allowed = int(0.05 * len(g) + 1e-9)
    best = None
    for r in [round(1 + 0.05 * k, 2) for k in range(41)]:
        cand = np.sort(g[ratio > r])[::-1]
        tg = 0.0 if len(cand) <= allowed else cand[allowed] * (1 + 1e-9)
        s = two_condition(F, tg, r)[0]
        if best is None or s > best[0]:
            best = (s, r, tg)
    return best


def params(p, t, pname="p"):
    return f"t = {t:.4f}" + ("" if p is None else f", {pname} = {p}")


def halves(even_dir, odd_dir):
    F = {"even": features(even_dir), "odd": features(odd_dir)}
    print("| rule | tuned on | parameters | in-split | scored on | success | false alarms | top-1 |")
    print("|---|---|---|---|---|---|---|---|")
    for name, (rule, grid) in RULES.items():
        for a, b in (("even", "odd"), ("odd", "even")):
            s0, p, t = tune(F[a], rule, grid)
            s, fa, t1 = score(F[b], rule, p, t)
            print(f"| {name} | {a} | {params(p, t)} | {s0:.1f} % | {b} | {s:.1f} % | {fa:.1f} % | {t1:.1f} % |")
    for a, b in (("even", "odd"), ("odd", "even")):
        s0, r, tg = tune_two_condition(F[a])
        s, fa = two_condition(F[b], tg, r)
        t1 = 100 * np.mean(F[b]["other"]["hit"])
        print(f"| nn > t_g AND nn / median > r | {a} | t_g = {tg:.4f}, r = {r} | {s0:.1f} % | {b} | {s:.1f} % | {fa:.1f} % | {t1:.1f} % |")


def frozen(tune_dir, scored):
    """Each rule tuned on `tune_dir` (parameter and threshold), scored on every NAME=DUMP."""
    T = features(tune_dir)
    S = [(name, features(d)) for name, d in (x.split("=", 1) for x in scored)]
    print("| rule | parameters | " + " | ".join(n for n, _ in S) + " |")
    print("|---|---|" + "---|" * len(S))
    for name, (rule, grid) in RULES.items():
        _, p, t = tune(T, rule, grid)
        cells = ["%.1f %% / %.1f %%" % score(F, rule, p, t)[:2] for _, F in S]
        print(f"| {name} | {params(p, t)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "halves":
        halves(sys.argv[2], sys.argv[3])
    elif len(sys.argv) >= 4 and sys.argv[1] == "frozen":
        frozen(sys.argv[2], sys.argv[3:])
    else:
        sys.exit(__doc__)
