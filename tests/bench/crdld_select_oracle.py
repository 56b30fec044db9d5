#!/usr/bin/env python3
"""Diagnostic: how much better `exg_or_learned` could choose between its two detections, and whether a learned
chooser does.

    python3 tests/bench/crdld_select_oracle.py EXG_DIR EXG.csv NET_DIR NET.csv [DEFAULT.csv]

EXG_DIR / NET_DIR are `rowpilot detect` folders of ExG alone (`evidence = "exg"`) and the learned evidence alone
(`evidence = "learned"`, each block by nets trained without it), the tables their `crdld_eval.py --per-image`
scores. Prints the success of each, of the default (DEFAULT.csv, if given), of the oracle (an image counts if
either is right), and of a logistic regression that picks per image the detection with the higher predicted
chance of being right, from features of both detections (comb score S and centre-tooth ratio T, plant cover,
number of rows, median spacing, centre-row angle, V's direction and log distance from the bottom centre, and
how far the two centre rows are apart at the bottom and in angle), fitted on three blocks of indices and
applied to the fourth (blocked, like the nets). The chooser sees both detections, so it would cost the time
of both; it is an upper bound for choosing from these numbers. Only numpy is needed.

Session 25 (crates/rowpilot-vision/JOURNAL.md): ExG 67.6 %, the seed-0 net 66.5 %, the default 70.0 %, the oracle 78.7 % (upright 86.1
%), the logistic chooser 68.7 % (upright 75.8 %): what decides which is right is not in these numbers.
"""
import csv
import json
import math
import sys

import numpy as np


def table(path):
    with open(path) as f:
        return {int(r["image"]): r for r in csv.DictReader(f)}


def right(r):
    try:
        return r["detected"] == "True" and float(r["d_theta"]) <= 5 and float(r["d_bottom"]) <= 20
    except (KeyError, ValueError):
        return False


def features(j):
    c = j.get("center")
    v = j.get("vanishing_point") or [256.0, -1000.0]
    s, t = j.get("comb") or [0.0, 0.0]
    xs = sorted(r[0] for r in j.get("rows") or [])
    sp = float(np.median(np.diff(xs))) / 512 if len(xs) > 1 else 0.0
    th = math.degrees(math.atan((c[2] - c[0]) / (c[3] - c[1]))) if c and c[3] != c[1] else 0.0
    f = [s, t, j.get("cover", 0.0), len(xs), sp, th, math.atan2(v[0] - 256, 511 - v[1]),
         math.log(max(1.0, 511 - v[1]))]
    return f, (c[0] if c else 1e4), th


def logistic(x, y, l2=1e-2, iters=50):
    """Newton's method on the L2-regularised log-likelihood (the intercept not penalised)."""
    x = np.hstack([x, np.ones((len(x), 1))])
    w = np.zeros(x.shape[1])
    reg = np.full(x.shape[1], l2)
    reg[-1] = 0.0
    for _ in range(iters):
        p = 1 / (1 + np.exp(-x @ w))
        g = x.T @ (p - y) + reg * w
        h = (x * (p * (1 - p))[:, None]).T @ x + np.diag(reg + 1e-9)
        w -= np.linalg.solve(h, g)
    return w


def predict(w, x):
    return 1 / (1 + np.exp(-(np.hstack([x, np.ones((len(x), 1))]) @ w)))


def main():
    if len(sys.argv) not in (5, 6):
        sys.exit(__doc__)
    ed, et, nd, nt = sys.argv[1:5]
    te, tn = table(et), table(nt)
    td = table(sys.argv[5]) if len(sys.argv) == 6 else None
    ids = sorted(set(te) & set(tn))
    n = len(ids)
    x, ye, yn, up = [], [], [], []
    for i in ids:
        with open(f"{ed}/{i}.json") as f:
            fe, xe, the = features(json.load(f))
        with open(f"{nd}/{i}.json") as f:
            fn, xn, thn = features(json.load(f))
        x.append(fe + fn + [abs(xe - xn) / 50, abs(the - thn) / 5])
        ye.append(right(te[i]))
        yn.append(right(tn[i]))
        g = te[i].get("gt_theta", "")
        up.append(g != "" and abs(float(g)) <= 15)
    x, ye, yn, up = np.array(x), np.array(ye), np.array(yn), np.array(up)
    x = (x - x.mean(0)) / (x.std(0) + 1e-9)
    block = np.array([k * 4 // n for k in range(n)])
    pick = np.zeros(n, bool)
    for b in range(4):
        tr, ts = block != b, block == b
        we, wn = logistic(x[tr], ye[tr].astype(float)), logistic(x[tr], yn[tr].astype(float))
        pick[ts] = predict(we, x[ts]) > predict(wn, x[ts])
    chosen = np.where(pick, ye, yn)

    def show(name, ok):
        print(f"{name:34s} {100 * ok.mean():5.1f} %   upright {100 * ok[up].mean():5.1f} %")

    print(f"{n} images, {up.sum()} upright")
    show("ExG alone", ye)
    show("the net alone", yn)
    if td is not None:
        show("the default", np.array([right(td[i]) for i in ids]))
    show("oracle (either right)", ye | yn)
    show(f"logistic chooser (ExG {pick.sum()} times)", chosen)


if __name__ == "__main__":
    main()
