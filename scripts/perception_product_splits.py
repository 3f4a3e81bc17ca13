#!/usr/bin/env python3
"""Does the pipeline's rule carry over to products it never saw? (issue 15, the content centre)

Scores feature variants of `perception eval --dump` output of the GroZi crops (every crop, all
60 shared products) under a product-split protocol: the 60 products are split at random into
two halves of 30 (`--splits` times, both directions); a transform that needs fitting (the
centre, a PCA) is fitted on the tuning half's crops only, without labels; the global
nearest-neighbour threshold is calibrated on the tuning half (cross-fitted over 5 folds of its
products, so that it is measured on products the transform did not see) for `--fa` false alarms
on 200 clean rows per fold, frozen, and scored on 500 new rows of 5-9 + 1 of the other half
(success: the anomaly is the top item and above the threshold). Prints the mean over splits,
the range, and `oracle@5`: the success at a threshold set on the scored half itself for 5 %
(how separable unseen products are, calibration aside). numpy only.

    shelfbot perception eval --data ../shared/data/grozi/products --sets 500 --seed 1 \\
        --encoders efficientnet-lite0-uncentred --calibration none --dump /tmp/grozi-raw
    python3 scripts/perception_product_splits.py /tmp/grozi-raw [--fa 0.04] [--splits 10]
"""
import argparse
import json

import numpy as np


def unit(x):
    n = np.linalg.norm(x, axis=1, keepdims=True)
    return x / np.where(n > 0, n, 1)


def load(d):
    meta = json.load(open(f"{d}/sets.json"))
    enc = next(k.split(".")[0] for k in meta["dims"])
    parts = {}
    for p in ("colour", "content"):
        dim = meta["dims"][f"{enc}.{p}"]
        x = np.fromfile(f"{d}/{enc}.{p}.f32", dtype="<f4").reshape(-1, dim)
        parts[p] = x.astype(np.float64)
    return parts["colour"], parts["content"], np.array(meta["fine"])


def make_sets(fine, prods, rng, n):
    idx = {p: np.where(fine == p)[0] for p in prods}
    clean, other = [], []
    for _ in range(n):
        k = rng.integers(5, 10)
        p = prods[rng.integers(len(prods))]
        clean.append(rng.choice(idx[p], size=min(k + 1, len(idx[p])), replace=False))
        p = prods[rng.integers(len(prods))]
        q = p
        while q == p:
            q = prods[rng.integers(len(prods))]
        m = rng.choice(idx[p], size=min(k, len(idx[p])), replace=False)
        pos = rng.integers(len(m) + 1)
        other.append((np.insert(m, pos, idx[q][rng.integers(len(idx[q]))]), pos))
    return clean, other


def nn_top(e):
    """The top item (last maximum, as the Rust rule) and its nearest-neighbour distance."""
    d = np.sqrt(np.maximum(((e[:, None] - e[None]) ** 2).sum(-1), 0))
    np.fill_diagonal(d, np.inf)
    nn = d.min(1)
    top = len(e) - 1 - int(nn[::-1].argmax())
    return top, nn[top]


def threshold(clean_scores, fa):
    s = np.sort(clean_scores)[::-1]
    return s[int(np.floor(fa * len(s)))]


def evaluate(build, fine, fa, splits, seed, folds=5):
    prods = sorted(set(fine))
    rng = np.random.default_rng(seed)
    res = []
    for _ in range(splits):
        perm = rng.permutation(len(prods))
        halves = [[prods[i] for i in perm[:30]], [prods[i] for i in perm[30:]]]
        for tune, test in (halves, halves[::-1]):
            scores = []
            for f in range(folds):
                held = tune[f::folds]
                e = build(np.where(np.isin(fine, [p for p in tune if p not in held]))[0])
                scores += [nn_top(e[m])[1] for m in make_sets(fine, held, rng, 200)[0]]
            t = threshold(np.array(scores), fa)
            e = build(np.where(np.isin(fine, tune))[0])
            clean, other = make_sets(fine, test, rng, 500)
            c = np.array([nn_top(e[m])[1] for m in clean])
            o = [(nn_top(e[m]), pos) for m, pos in other]
            hit = np.array([top == pos for (top, _), pos in o])
            g = np.array([g for (_, g), _ in o])
            res.append((np.mean(hit & (g > t)), np.mean(c > t), hit.mean(),
                        np.mean(hit & (g > threshold(c, 0.05)))))
    return np.array(res)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dump")
    ap.add_argument("--fa", type=float, default=0.05)
    ap.add_argument("--splits", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    col, con, fine = load(a.dump)
    uc, con = unit(col), unit(con)
    sq = np.sqrt(np.maximum(con, 0))

    def pca_whiten(ix, k=128, eps=1.0):
        mu = con[ix].mean(0)
        _, s, vt = np.linalg.svd(con[ix] - mu, full_matrices=False)
        s = s / np.sqrt(len(ix))
        return np.hstack([uc, unit((con - mu) @ vt[:k].T / (s[:k] + eps * s[0]))])

    variants = {
        "uncentred (before)": lambda ix: np.hstack([uc, con]),
        "centred": lambda ix: np.hstack([uc, unit(con - con[ix].mean(0))]),
        "sqrt, centred (shipped)": lambda ix: np.hstack([uc, unit(sq - sq[ix].mean(0))]),
        "pca-whitened 128": pca_whiten,
    }
    print(f"GroZi product splits: {a.splits} x 2 directions, threshold for {a.fa:.0%} "
          "false alarms on the tuning half (cross-fitted)")
    print("| content of `both` | success | false alarms | top-1 | oracle@5 | splits over 5 % FA |")
    print("|---|---|---|---|---|---|")
    for name, build in variants.items():
        r = evaluate(build, fine, a.fa, a.splits, a.seed)
        m, lo, hi = r.mean(0) * 100, r.min(0) * 100, r.max(0) * 100
        print(f"| {name} | {m[0]:.1f} % ({lo[0]:.1f}-{hi[0]:.1f}) | {m[1]:.1f} % "
              f"({lo[1]:.1f}-{hi[1]:.1f}) | {m[2]:.1f} % | {m[3]:.1f} % | "
              f"{np.mean(r[:, 1] > 0.05):.0%} |", flush=True)


if __name__ == "__main__":
    main()
