#!/usr/bin/env python3
"""Offline comparison of outlier decision rules on dumped Co-AD embeddings (numpy only).

    shelfbot perception eval --data ../shared/data/grocery --split train-holdout --sets 500 \
        --seed 1 --dump /tmp/pe/full
    python3 scripts/perception_rules.py /tmp/pe/full [--fit /tmp/pe/fit]

For each model's colour slice it prints the top-1 rate and, for several row statistics, the
exact-success rate on other-coarse / same-coarse sets when the threshold is set so that at most
5 % of the split's clean rows raise a flag (at most one flag per row; calibrated on the same
split, as `eval --calibrate-fa` does). Item scores: `sum` (the paper's row sum), `med` (median
distance to the others), `half` (mean distance to the nearest half of the others, the k-NN
ratio rule), `knn2`. Row statistics: `box` ((top - Q3) / IQR), `mratio` (top / median score),
`rz` (leave-one-out robust z with MAD), `gap` ((top - 2nd) / (2nd - median)), `z`.
With `--fit DIR` (a dump of `--split train-fit`), it also fits Fisher LDA on the train-fit
labels and scores the projected holdout slices. `--overlap` prints, per model, percentiles of
the row statistic top score / second score (item score `half`, Euclidean) on clean rows and on
other-coarse sets whose anomaly is ranked first: where they overlap, no threshold separates
them. `--softmax FITDIR` trains a multinomial logistic regression (numpy, full-batch Adam, L2)
on the train-fit dump's fine labels for each model's colour slice, prints its accuracy on
this split's photos, and scores the sets with the square roots of its class probabilities as
embeddings: a supervised upper reference that Co-AD (no labels) does not have.
"""
import json
import sys

import numpy as np


def load_dump(d):
    meta = json.load(open(f"{d}/sets.json"))

    def load(name, part):
        k = f"{name}.{part}"
        return np.fromfile(f"{d}/{k}.f32", dtype="<f4").reshape(-1, meta["dims"][k]).astype(np.float64)

    sets = {v: [(np.array(s["members"]), s["anomaly"]) for s in meta[v]] for v in ["other", "same", "clean"]}
    return meta, load, sets


def pdist(x, metric):
    if metric == "cos":
        n = np.linalg.norm(x, axis=1, keepdims=True)
        n[n == 0] = 1
        y = x / n
        d = 1 - y @ y.T
    else:
        sq = (x**2).sum(1)
        d = np.sqrt(np.maximum(sq[:, None] + sq[None] - 2 * x @ x.T, 0))
    np.fill_diagonal(d, 0)
    return d


def item_scores(d, kind):
    n = len(d)
    o = np.sort(d + np.diag(np.full(n, np.inf)), axis=1)[:, :-1]
    if kind == "sum":
        return d.sum(1)
    if kind == "med":
        return np.median(o, axis=1)
    if kind == "half":
        return o[:, : max(1, (n - 1) // 2)].mean(1)
    if kind == "knn2":
        return o[:, :2].mean(1)
    raise ValueError(kind)


def row_stat(s, kind):
    o = np.sort(s)
    top, rest = o[-1], o[:-1]
    if kind == "box":
        q1, q3 = np.percentile(o, [25, 75])
        return (top - q3) / (q3 - q1) if q3 > q1 else (np.inf if top > q3 else 0)
    if kind == "mratio":
        m = np.median(o)
        return top / m if m > 0 else 0
    if kind == "rz":
        m = np.median(rest)
        mad = np.median(np.abs(rest - m)) * 1.4826
        return (top - m) / mad if mad > 0 else 0
    if kind == "gap":
        return (top - rest[-1]) / (rest[-1] - np.median(rest) + 1e-12)
    if kind == "z":
        return (top - rest.mean()) / (rest.std() + 1e-12)
    raise ValueError(kind)


STATS = ["box", "mratio", "rz", "gap", "z"]


def evaluate(sets, feat, metric, ik, fa=0.05):
    out = {}
    for v, ss in sets.items():
        out[v] = []
        for m, a in ss:
            s = item_scores(pdist(feat[m], metric), ik)
            out[v].append((int(np.argmax(s)), a, s))
    top1 = {v: np.mean([t == a for t, a, _ in out[v]]) for v in ["other", "same"]}
    res = {}
    for rk in STATS:
        st = {v: np.array([row_stat(s, rk) for _, _, s in out[v]]) for v in out}
        thr = np.quantile(st["clean"], 1 - fa, method="higher")
        res[rk] = [np.mean([(t == a) and x > thr for (t, a, _), x in zip(out[v], st[v])]) for v in ["other", "same"]]
    return top1, res


def lda(x, y, k, reg):
    mu = x.mean(0)
    d = x.shape[1]
    sw = np.zeros((d, d))
    sb = np.zeros((d, d))
    for c in np.unique(y):
        xc = x[y == c]
        mc = xc.mean(0)
        sw += (xc - mc).T @ (xc - mc)
        sb += len(xc) * np.outer(mc - mu, mc - mu)
    sw = sw / len(x) + reg * np.trace(sw / len(x)) / d * np.eye(d)
    w, v = np.linalg.eigh(sw)
    wm = v / np.sqrt(w)
    _, u = np.linalg.eigh(wm.T @ (sb / len(x)) @ wm)
    return mu, wm @ u[:, ::-1][:, :k]


def softmax_fit(x, y, l2, iters=600, lr=0.05):
    classes = np.unique(y)
    yi = np.searchsorted(classes, y)
    mu, sd = x.mean(0), x.std(0) + 1e-6
    z = (x - mu) / sd
    w = np.zeros((z.shape[1], len(classes)))
    b = np.zeros(len(classes))
    onehot = np.eye(len(classes))[yi]
    m = [np.zeros_like(w), np.zeros_like(b)]
    v = [np.zeros_like(w), np.zeros_like(b)]
    for t in range(1, iters + 1):
        logits = z @ w + b
        logits -= logits.max(1, keepdims=True)
        p = np.exp(logits)
        p /= p.sum(1, keepdims=True)
        g = (p - onehot) / len(z)
        grads = [z.T @ g + l2 * w, g.sum(0)]
        for k, (param, grad) in enumerate(zip([w, b], grads)):
            m[k] = 0.9 * m[k] + 0.1 * grad
            v[k] = 0.999 * v[k] + 0.001 * grad * grad
            param -= lr * (m[k] / (1 - 0.9**t)) / (np.sqrt(v[k] / (1 - 0.999**t)) + 1e-8)

    def proba(xx):
        lg = ((xx - mu) / sd) @ w + b
        lg -= lg.max(1, keepdims=True)
        e = np.exp(lg)
        return e / e.sum(1, keepdims=True)

    return classes, proba


def line(label, top1, res):
    return f"{label:44s} top1 {100 * top1['other']:5.1f} {100 * top1['same']:5.1f} | " + " ".join(
        f"{k}:{100 * v[0]:4.1f}/{100 * v[1]:4.1f}" for k, v in res.items()
    )


def main():
    meta, load, sets = load_dump(sys.argv[1])
    fit = sys.argv[sys.argv.index("--fit") + 1] if "--fit" in sys.argv else None
    models = [
        m for m in ["colour-histogram", "joint-histogram", "vit-cm", "vit-cm-dwt"] if f"{m}.colour" in meta["dims"]
    ]
    if "--softmax" in sys.argv:
        fmeta, fload, _ = load_dump(sys.argv[sys.argv.index("--softmax") + 1])
        y, yh = np.array(fmeta["fine"]), np.array(meta["fine"])
        for name in models:
            for l2 in [1e-2, 1e-3]:
                classes, proba = softmax_fit(fload(name, "colour"), y, l2)
                p = proba(load(name, "colour"))
                acc = np.mean(classes[p.argmax(1)] == yh)
                label = f"{name} softmax(train-fit, l2 {l2:g}) acc {100 * acc:.1f}"
                print(line(label, *evaluate(sets, np.sqrt(p), "euc", "half")), flush=True)
        return
    if "--overlap" in sys.argv:
        print("top/2nd score (half, euclidean): clean rows p50 p90 p95 p99 | ranked-first anomalies p10 p25 p50 p75")
        for name in models:
            x = load(name, "colour")

            def ratio(m):
                s = np.sort(item_scores(pdist(x[m], "euc"), "half"))
                return s[-1] / s[-2] if s[-2] > 0 else np.inf

            clean = [ratio(m) for m, _ in sets["clean"]]
            anom = [
                ratio(m)
                for m, a in sets["other"]
                if int(np.argmax(item_scores(pdist(x[m], "euc"), "half"))) == a
            ]
            c = np.percentile(clean, [50, 90, 95, 99])
            q = np.percentile(anom, [10, 25, 50, 75])
            print(f"{name:18s} " + " ".join(f"{v:5.2f}" for v in c) + " | " + " ".join(f"{v:5.2f}" for v in q))
        return
    print("config (colour slice) | top-1 other same | calibrated success other/same at <= 5 % false alarms")
    for name in models:
        x = load(name, "colour")
        for metric in ["euc", "cos"]:
            for ik in ["sum", "med", "half", "knn2"]:
                print(line(f"{name} {metric} {ik}", *evaluate(sets, x, metric, ik)), flush=True)
    if fit:
        fmeta, fload, _ = load_dump(fit)
        y = np.array(fmeta["fine"])
        for name in models:
            mu, p = lda(fload(name, "colour"), y, 16, 0.1)
            x = (load(name, "colour") - mu) @ p
            for metric in ["euc", "cos"]:
                print(line(f"{name}+LDA16(train-fit) {metric} sum", *evaluate(sets, x, metric, "sum")), flush=True)


if __name__ == "__main__":
    main()
