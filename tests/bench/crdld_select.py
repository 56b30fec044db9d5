#!/usr/bin/env python3
"""Fits `exg_trust`, the rule by which the default evidence on photos (`exg_or_learned`) keeps ExG's detection or
asks the learned net, and scores it with the images of each block left out of the fit.

    python3 tests/bench/crdld_select.py EXG_DIR EXG.csv LEARNED.csv [C] [--out OUT.csv]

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

The fit: for each cover limit L (`exg_max_cover`: at ExG cover ≥ L the net runs at once), a logistic regression
(L2, strength C on standardised features, as scikit-learn's default solver minimises ½|w|² + C Σ log-loss) of
"ExG is right" on (S, T) over the images below L where exactly one of the two is right; the L (and its rule)
with the best success wins. It prints [a, b, c] for `exg_trust` (ExG kept when a·S + b·T + c > 0) and L, the
rule's success on all images, its success when each of the 4 index blocks is decided by a limit and rule
fitted on the other three, and the success of VpConfig's defaults. With --out, writes the per-image table of
that cross-validated choice (each image's row from EXG.csv or LEARNED.csv) for crdld_halves.py and
crdld_hard.py. Needs numpy.
"""
import csv
import json
import os
import sys

import numpy as np

# VpConfig's defaults: exg_trust, exg_max_cover.
DEFAULT = ([1.08, 1.69, -2.25], 0.19)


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
    args = sys.argv[1:]
    out = None
    if "--out" in args:
        k = args.index("--out")
        if k + 1 >= len(args):
            sys.exit(__doc__)
        out = args[k + 1]
        del args[k:k + 2]
    if len(args) not in (3, 4):
        sys.exit(__doc__)
    exg_dir, exg_csv, learned_csv = args[:3]
    c = float(args[3]) if len(args) == 4 else 0.3
    te, tl = table(exg_csv), table(learned_csv)
    if [r["image"] for r in te] != [r["image"] for r in tl]:
        sys.exit(f"{exg_csv} and {learned_csv} do not hold the same images")
    n = len(te)
    se = np.array([within(r) for r in te])
    sl = np.array([within(r) for r in tl])
    up = np.array([r["gt_theta"] not in ("", "nan") and abs(float(r["gt_theta"])) <= 15 for r in te])
    feats = np.zeros((n, 2))
    has = np.zeros(n, bool)
    cover = np.zeros(n)
    for k, r in enumerate(te):
        j = json.load(open(os.path.join(exg_dir, f"{r['image']}.json")))
        cover[k] = j["cover"]
        if j.get("comb") is not None:
            feats[k], has[k] = j["comb"], True
    differ = se != sl

    def rule(w, b, thr):
        return has & (cover < thr) & (feats @ w + b > 0)

    def choose(sel):
        """The cover limit and the rule fitted below it that score best on the images `sel`."""
        best = None
        for thr in list(np.round(np.arange(0.10, 0.405, 0.01), 2)) + [np.inf]:
            tr = sel & differ & has & (cover < thr)
            if tr.sum() < 20 or len(set(se[tr])) < 2:
                continue
            w, b = fit(feats[tr], se[tr].astype(float), c)
            score = np.where(rule(w, b, thr), se, sl)[sel].mean()
            if best is None or score > best[0] + 1e-12:
                best = (score, thr, w, b)
        return best[1:]

    def report(name, keep, direct=None):
        s = np.where(keep, se, sl)
        extra = f", net at once on {100 * direct.mean():4.1f} %" if direct is not None else ""
        print(f"{name:40s} {100 * s.mean():5.1f} %  upright {100 * s[up].mean():5.1f} %  "
              f"rotated {100 * s[~up].mean():5.1f} %  ExG kept on {100 * keep.mean():4.1f} %{extra}")

    print(f"{n} images; ExG right on {se.sum()}, learned on {sl.sum()}, exactly one on {differ.sum()}")
    report("ExG only", np.ones(n, bool))
    report("learned only", np.zeros(n, bool))
    report("oracle (the right one if any)", se)
    thr, w, b = choose(np.ones(n, bool))
    print(f"exg_trust = [{w[0]:.2f}, {w[1]:.2f}, {b:.2f}], exg_max_cover = {thr}   (C = {c})")
    report("that rule, on all images", rule(w, b, thr), cover >= thr)
    blk = np.arange(n) * 4 // n
    keep = np.zeros(n, bool)
    for k in range(4):
        tk, wk, bk = choose(blk != k)
        keep[blk == k] = rule(wk, bk, tk)[blk == k]
        print(f"  fitted without block {k}: [{wk[0]:.2f}, {wk[1]:.2f}, {bk:.2f}], cover < {tk}")
    report("each block by the other three", keep)
    if out:
        with open(out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(te[0].keys()))
            w.writeheader()
            w.writerows(te[k] if keep[k] else tl[k] for k in range(n))
    report(f"the default {DEFAULT}", rule(np.array(DEFAULT[0][:2]), DEFAULT[0][2], DEFAULT[1]),
           cover >= DEFAULT[1])


if __name__ == "__main__":
    main()
