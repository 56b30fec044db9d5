#!/usr/bin/env python3
"""Fits `exg_trust`, the rule by which the default evidence on photos (`exg_or_learned`) keeps ExG's detection or
asks the learned net, and scores it with the images of each block left out of the fit.

    python3 tests/bench/crdld_select.py EXG_DIR EXG.csv LEARNED.csv [C]

EXG_DIR holds `rowpilot detect`'s JSON files of the CRDLD images with `evidence = "exg"` (each has "comb": [S, T],
the unclamped periodicity score and the centre row's tooth share); EXG.csv is the evaluator's per-image table of
that directory; LEARNED.csv a per-image table in which each image was detected by a net that has not seen its
block (`crdld_cv.py --blocked`, the nets of `train_rownet.py --leave-out-block 0 ... 3`). So:

    printf 'evidence = "exg"\\n' > exg.toml
    ./target/release/rowpilot detect ../shared/data/crdld-train/image --out exg --config exg.toml
    python3 ../shared/bench/crdld_eval.py --labels ../shared/data/crdld-train/label --pred exg --split none \\
        --per-image exg.csv
    (learned.csv: see crdld_cv.py, with --blocked)
    python3 tests/bench/crdld_select.py exg exg.csv learned.csv

The fit: a logistic regression (L2, strength C on standardised features, as scikit-learn's default solver
minimises ½|w|² + C Σ log-loss) of "ExG is right" on (S, T), over the images where exactly one of the two is
right. It prints [a, b, c] for `exg_trust` (ExG kept when a·S + b·T + c > 0), the rule's success on all images,
and its success when each of the 4 index blocks is decided by a rule fitted on the other three. Needs numpy.
"""
import csv
import json
import os
import sys

import numpy as np


def within(r):
    """Success@(5°, 20 px) as crdld_eval.py counts it (a missed image fails)."""
    try:
        return r["detected"] == "True" and float(r["d_theta"]) <= 5 and float(r["d_bottom"]) <= 20
    except ValueError:
        return False


def table(path):
    rows = {int(r["image"]): r for r in csv.DictReader(open(path))}
    return [rows[i] for i in sorted(rows)]


def fit(x, y, c):
    """Logistic regression by Newton's method: returns (w, b) in the units of x."""
    mu, sd = x.mean(0), x.std(0) + 1e-12
    z = np.column_stack([(x - mu) / sd, np.ones(len(x))])
    beta = np.zeros(z.shape[1])
    reg = np.diag([1.0 / c] * x.shape[1] + [0.0])
    for _ in range(100):
        p = 1.0 / (1.0 + np.exp(-z @ beta))
        grad = z.T @ (p - y) + reg @ beta
        hess = (z * (p * (1 - p))[:, None]).T @ z + reg
        step = np.linalg.solve(hess, grad)
        beta -= step
        if np.abs(step).max() < 1e-10:
            break
    w = beta[:-1] / sd
    return w, beta[-1] - (w * mu).sum()


def main():
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    exg_dir, exg_csv, learned_csv = sys.argv[1:4]
    c = float(sys.argv[4]) if len(sys.argv) == 5 else 0.3
    te, tl = table(exg_csv), table(learned_csv)
    if [r["image"] for r in te] != [r["image"] for r in tl]:
        sys.exit(f"{exg_csv} and {learned_csv} do not hold the same images")
    n = len(te)
    se = np.array([within(r) for r in te])
    sl = np.array([within(r) for r in tl])
    up = np.array([r["gt_theta"] not in ("", "nan") and abs(float(r["gt_theta"])) <= 15 for r in te])
    feats = np.zeros((n, 2))
    has = np.zeros(n, bool)
    for k, r in enumerate(te):
        j = json.load(open(os.path.join(exg_dir, f"{r['image']}.json")))
        if j.get("comb") is not None:
            feats[k], has[k] = j["comb"], True
    differ = se != sl

    def rule(w, b):
        return has & (feats @ w + b > 0)

    def report(name, keep):
        s = np.where(keep, se, sl)
        print(f"{name:34s} {100 * s.mean():5.1f} %  upright {100 * s[up].mean():5.1f} %  "
              f"rotated {100 * s[~up].mean():5.1f} %  ExG kept on {100 * keep.mean():4.1f} %")

    print(f"{n} images; ExG right on {se.sum()}, learned on {sl.sum()}, exactly one on {differ.sum()}")
    report("ExG only", np.ones(n, bool))
    report("learned only", np.zeros(n, bool))
    report("oracle (the right one if any)", se & ~sl | se & sl)
    w, b = fit(feats[differ & has], se[differ & has].astype(float), c)
    print(f"exg_trust = [{w[0]:.2f}, {w[1]:.2f}, {b:.2f}]   (C = {c})")
    report("that rule, on all images", rule(w, b))
    blk = np.arange(n) * 4 // n
    keep = np.zeros(n, bool)
    for k in range(4):
        tr = differ & has & (blk != k)
        wk, bk = fit(feats[tr], se[tr].astype(float), c)
        keep[blk == k] = rule(wk, bk)[blk == k]
        print(f"  fitted without block {k}: [{wk[0]:.2f}, {wk[1]:.2f}, {bk:.2f}]")
    report("each block by the other three", keep)
    w0 = np.array([1.42, 1.69])
    report("the default [1.42, 1.69, -2.98]", rule(w0, -2.98))


if __name__ == "__main__":
    main()
