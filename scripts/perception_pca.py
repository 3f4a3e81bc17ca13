#!/usr/bin/env python3
"""Does an unsupervised PCA of the EfficientNet-Lite0 features help the global rules?

Fits a PCA (no labels) on the `train-fit` dump of `efficientnet-lite0` and scores the global
nearest-neighbour / k-NN / mean rules on the `train-holdout` dump's sets, each threshold set
for <= 5 % false alarms on that split's clean rows (the tuning protocol of
`perception eval --calibrate-fa 0.05`). numpy only.

    shelfbot perception eval --data ../shared/data/grocery --split train-fit --sets 20 \\
        --encoders efficientnet-lite0 --calibration none --dump /tmp/dump-fit
    shelfbot perception eval --data ../shared/data/grocery --split train-holdout --sets 500 --seed 1 \\
        --encoders efficientnet-lite0 --calibration none --dump /tmp/dump-ho
    python3 scripts/perception_pca.py /tmp/dump-fit /tmp/dump-ho
"""
import json
import sys

import numpy as np


def load(d, part):
    meta = json.load(open(f"{d}/sets.json"))
    dim = meta["dims"][f"efficientnet-lite0.{part}"]
    x = np.fromfile(f"{d}/efficientnet-lite0.{part}.f32", dtype="<f4").reshape(-1, dim)
    return x.astype(np.float64), meta


def unit(x):
    n = np.linalg.norm(x, axis=1, keepdims=True)
    return x / np.where(n > 0, n, 1)


def stat(e, kind):
    d = np.sqrt(((e[:, None, :] - e[None, :, :]) ** 2).sum(-1))
    n = len(e)
    o = np.sort(d + np.diag(np.full(n, np.inf)), axis=1)[:, : n - 1]
    k = {"nn": 1, "knn": max(1, (n - 1) // 2), "mean": n - 1}[kind]
    return o[:, :k].mean(1)


def score(emb, meta, kind):
    clean = [stat(emb[s["members"]], kind).max() for s in meta["clean"]]
    t = sorted(clean, reverse=True)[int(0.05 * len(clean) + 1e-9)] * (1 + 1e-9)
    ok = 0
    for s in meta["other"]:
        sc = stat(emb[s["members"]], kind)
        ok += int(sc.argmax() == s["anomaly"] and sc.max() > t)
    fa = sum(c > t for c in clean) / len(clean)
    return ok / len(meta["other"]), fa


def main():
    fit_dir, ho_dir = sys.argv[1], sys.argv[2]
    fit, _ = load(fit_dir, "content")
    ho, meta = load(ho_dir, "content")
    col, _ = load(ho_dir, "colour")
    mean = fit.mean(0)
    _, s, vt = np.linalg.svd(fit - mean, full_matrices=False)
    print("| content features | colour | nn | knn | mean |")
    print("|---|---|---|---|---|")
    variants = [("Lite0 (1280, unit)", ho)]
    for k in (32, 64, 128):
        p = (ho - mean) @ vt[:k].T
        variants.append((f"PCA-{k}, unit", unit(p)))
        variants.append((f"PCA-{k} whitened, unit", unit(p / s[:k])))
    for name, c in variants:
        for wcol in (0.0, 1.0):
            e = np.hstack([unit(c), wcol * unit(col)]) if wcol else unit(c)
            cells = []
            for kind in ("nn", "knn", "mean"):
                succ, fa = score(e, meta, kind)
                cells.append(f"{100 * succ:.1f} % / {100 * fa:.1f} %")
            print(f"| {name} | {'joint histogram' if wcol else '-'} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
