#!/usr/bin/env python3
"""Diagnostic: how the centre row fails on the upright CRDLD images, and whether the other rows would place it better.

    python3 tests/bench/crdld_center_anatomy.py PER_IMAGE.csv [--pred DIR] [--other OTHER.csv] [--gt GT_DIR]

PER_IMAGE.csv is `crdld_eval.py --per-image` of one detector (or a merged cross-validated table). Prints, for the
upright images (|gt angle| <= 15 deg), how many are right (5 deg, 20 px) and how the others fail: the angle within
5 deg with the bottom 20-40 px or further off, both wrong, the angle only, missed.

--pred DIR (the JSON files the table was scored from; they need "vanishing_point" and "rows"): for the images of
the first kind (angle right, bottom 20-40 px off), where V lies against the labelled centre line, and how far the
line from V to the labelled bottom crossing is from the label; then the success over all images if the centre
row's bottom crossing came from the other rows instead of its own cells (a straight line through the other teeth's
crossings, the mean of its two neighbours, a projective fit x = (a + b i) / (1 + c i), and 20 % blends of those with
the detector's own crossing).

--gt GT_DIR (crdld_eval.py --dump-gt): the upright success by the labelled rows' spacing at the bottom row.

--other OTHER.csv (another detector's table of the same images): on the first kind, how often the other detector's
bottom crossing errs to the same side of the label, and how often it fails too; with --pred, per evidence kept
(the JSON's "evidence"), on how many upright images the other is right where this one is wrong and the reverse.

Always: the share of upright images with the angle within 5 deg and the bottom within 10 / 15 / 20 / 25 / 30 px.
With --pred also: of the upright misses, on how many the labelled centre row is among the detected rows (then
the rule that picks the centre row is at fault, not the rows), and the upright success by the evidence kept.

Only numpy is needed. Session 18's numbers (crates/rowpilot-vision/JOURNAL.md) came from ExG's table and JSON files (`evidence = "exg"`), the
default's blocked table (`crdld_select.py ... --out`) and the blocked net's table as --other.
"""
import argparse
import csv
import json
import math
import os

import numpy as np


def num(r, k):
    try:
        return float(r[k])
    except (KeyError, ValueError):
        return float("nan")


def right(r):
    return r["detected"] == "True" and num(r, "d_theta") <= 5 and num(r, "d_bottom") <= 20


def upright(r):
    return abs(num(r, "gt_theta")) <= 15


def bottom_only(r):
    return r["detected"] == "True" and num(r, "d_theta") <= 5 and 20 < num(r, "d_bottom") <= 40


def x_at(seg, y):
    x1, y1, x2, y2 = seg[:4]
    return x1 + (x2 - x1) * (y - y1) / (y2 - y1)


def theta(seg):
    x1, y1, x2, y2 = seg[:4]
    return math.degrees(math.atan((x2 - x1) / (y2 - y1)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("table")
    ap.add_argument("--pred")
    ap.add_argument("--other")
    ap.add_argument("--gt", metavar="GT_DIR",
                    help="crdld_eval.py --dump-gt GT_DIR: the upright success by the labelled rows' spacing at the "
                         "bottom row (the median gap of their crossings; rows at least 40 px tall)")
    a = ap.parse_args()
    rows = {r["image"]: r for r in csv.DictReader(open(a.table))}
    up = [r for r in rows.values() if upright(r)]
    kinds = {"right": 0, "angle within 5 deg, bottom 20-40 px": 0, "angle within 5 deg, bottom > 40 px": 0,
             "both wrong": 0, "angle only": 0, "missed": 0}
    for r in up:
        if r["detected"] != "True":
            k = "missed"
        elif right(r):
            k = "right"
        elif num(r, "d_theta") <= 5:
            k = "angle within 5 deg, bottom 20-40 px" if num(r, "d_bottom") <= 40 else "angle within 5 deg, bottom > 40 px"
        elif num(r, "d_bottom") <= 20:
            k = "angle only"
        else:
            k = "both wrong"
        kinds[k] += 1
    print(f"upright images: {len(up)}")
    for k, v in kinds.items():
        print(f"  {k:40s} {v}")
    cdf = [100 * np.mean([r["detected"] == "True" and num(r, "d_theta") <= 5 and num(r, "d_bottom") <= t for r in up])
           for t in (10, 15, 20, 25, 30)]
    print("  angle within 5 deg and bottom within 10 / 15 / 20 / 25 / 30 px: "
          + " / ".join(f"{c:.1f}" for c in cdf) + " %")
    first = [s for s, r in rows.items() if upright(r) and bottom_only(r)]

    if a.gt:
        bands = {(0, 200): [0, 0], (200, 300): [0, 0], (300, 400): [0, 0], (400, 10000): [0, 0]}
        for r in up:
            stem = r["image"].rsplit(".", 1)[0]
            try:
                lines = json.load(open(os.path.join(a.gt, f"{stem}.json")))["rows"]
            except (OSError, ValueError, KeyError) as e:
                raise SystemExit(f"--gt: image {stem}: {e}")
            xs = sorted(x_at(l, 511.0) for l in lines if abs(l[3] - l[1]) >= 40)
            if len(xs) < 2:
                continue
            gap = float(np.median(np.diff(xs)))
            for (lo, hi), v in bands.items():
                if lo <= gap < hi:
                    v[0] += right(r)
                    v[1] += 1
        for (lo, hi), (ok, n) in bands.items():
            if n:
                print(f"  labelled spacing at the bottom {lo}-{hi} px: {n:3d} images, right {100 * ok / n:.1f} %")

    other = {r["image"]: r for r in csv.DictReader(open(a.other))} if a.other else None
    if other is not None:
        same = fails = 0
        for s in first:
            o = other.get(s)
            if o is None or o["detected"] != "True":
                fails += 1
                continue
            e = num(rows[s], "pred_x_bottom") - num(rows[s], "gt_x_bottom")
            same += e * (num(o, "pred_x_bottom") - num(o, "gt_x_bottom")) > 0
            fails += not right(o)
        print(f"the other table on those {len(first)}: errs to the same side on {same}, fails too on {fails}")

    if not a.pred:
        return
    dets = {}
    for s in rows:
        path = os.path.join(a.pred, f"{s}.json")
        if os.path.exists(path):
            dets[s] = json.load(open(path))
    # The misses whose labelled centre row is one of the detected rows (within 5 deg and 20 px at the bottom):
    # there the rule that picks the centre row, not the rows, is at fault.
    missed = [r for r in up if not right(r)]
    listed = sum(
        any(abs(theta(l) - num(r, "gt_theta")) <= 5 and abs(x_at(l, 511) - num(r, "gt_x_bottom")) <= 20
            for l in dets.get(r["image"], {}).get("rows", []) if abs(l[3] - l[1]) > 1e-9)
        for r in missed)
    print(f"of the {len(missed)} upright misses, the labelled centre row is among the detected rows on {listed}")
    # By the evidence each detection kept (the JSON's "evidence"), and against --other on the same images.
    by = {}
    for r in up:
        e = dets.get(r["image"], {}).get("evidence", "none")
        v = by.setdefault(e, [0, 0, 0, 0])
        v[0] += 1
        v[1] += right(r)
        if other is not None and r["image"] in other:
            v[2] += right(other[r["image"]]) and not right(r)
            v[3] += right(r) and not right(other[r["image"]])
    for e, (n, ok, gain, loss) in sorted(by.items()):
        extra = f"; the other table right where this is wrong on {gain}, wrong where this is right on {loss}" if other else ""
        print(f"  evidence {e}: {n} upright images, right {100 * ok / n:.1f} %{extra}")
    within5 = within2 = near = 0
    for s in first:
        d = dets.get(s)
        v = d and d.get("vanishing_point")
        if not v:
            continue
        r = rows[s]
        xb, xt = num(r, "gt_x_bottom"), num(r, "gt_x_top")
        gx_at_v = xt + (xb - xt) / 511 * v[1]
        near += abs(v[0] - gx_at_v) <= 10
        err = abs(math.degrees(math.atan2(xb - v[0], 511 - v[1])) - num(r, "gt_theta"))
        within5 += err <= 5
        within2 += err <= 2
    print(f"of those {len(first)}: V within 10 px of the labelled line (at V's height) on {near}; the line from V to "
          f"the labelled bottom crossing within 2 deg of the label on {within2}, within 5 deg on {within5}")

    def fit(idx, xs, how):
        m = idx != 0
        if how == "line through the other teeth":
            return np.linalg.lstsq(np.c_[np.ones(m.sum()), idx[m]], xs[m], rcond=None)[0][0]
        if how == "mean of the two neighbours":
            nb = xs[np.abs(idx) == 1]
            return nb.mean() if len(nb) == 2 else None
        a_ = np.c_[np.ones(m.sum()), idx[m], -idx[m] * xs[m]]
        return np.linalg.lstsq(a_, xs[m], rcond=None)[0][0]

    scored = [r for r in rows.values() if r["gt_theta"] not in ("", "nan")]
    own = 100 * np.mean([right(r) for r in scored])
    for how in ("line through the other teeth", "mean of the two neighbours", "projective fit"):
        for w in (1.0, 0.2):
            ok = []
            for r in scored:
                d, good = dets.get(r["image"]), right(r)
                if d and d.get("center") and d.get("vanishing_point") and len(d.get("rows", [])) >= 4:
                    c, v = d["center"], d["vanishing_point"]
                    xs = sorted(x_at(l, 511) for l in d["rows"])
                    xc = x_at(c, 511)
                    ic = min(range(len(xs)), key=lambda i: abs(xs[i] - xc))
                    p = fit(np.arange(len(xs)) - ic, np.array(xs), how)
                    if p is not None:
                        seg = [w * p + (1 - w) * xc, 511.0, v[0], v[1]]
                        good = (abs(x_at(seg, 511) - num(r, "gt_x_bottom")) <= 20
                                and abs(theta(seg) - num(r, "gt_theta")) <= 5)
                ok.append(good)
            print(f"centre crossing from the {how}, weight {w:.1f}: {100 * np.mean(ok):5.1f} % "
                  f"(the detector's own: {own:5.1f} %)")


if __name__ == "__main__":
    main()
