#!/usr/bin/env python3
"""Diagnostic: is the detected vanishing point what the upright CRDLD misses get wrong?

    python3 tests/bench/crdld_vp_vs_labels.py PER_IMAGE.csv PRED_DIR GT_DIR

PER_IMAGE.csv is `crdld_eval.py --per-image` of the predictions in PRED_DIR (`rowpilot detect --out PRED_DIR`;
the JSON files need "vanishing_point"); GT_DIR is `crdld_eval.py --dump-gt GT_DIR` (the labels' rows). For the
upright images (|gt angle| <= 15 deg) it prints, for the images right at (5 deg, 20 px) and for the misses:
the median angle between the detected V and the labelled rows' common point (the least-squares intersection
of their lines, images with >= 3 labelled rows) as seen from the bottom centre, and the median |log| ratio of
their distances from it; then how many misses have the line from the detected V to the labelled bottom
crossing within 2 deg of the labelled centre line (V right, the bottom crossing wrong). Only numpy is needed.
Session 24's numbers (crates/rowpilot-vision/JOURNAL.md) came from the default's detections of the 750 training images.
"""
import csv
import json
import math
import sys

import numpy as np

YB = 511.0
XC = 255.5


def x_at(seg, y):
    x1, y1, x2, y2 = seg[:4]
    return x1 + (x2 - x1) * (y - y1) / (y2 - y1)


def meet(rows):
    """Least-squares common point of the rows' lines (homogeneous SVD), or None."""
    lines = []
    for s in rows:
        x1, y1, x2, y2 = s[:4]
        l = np.cross([x1, y1, 1.0], [x2, y2, 1.0])
        lines.append(l / np.linalg.norm(l[:2]))
    _, _, vt = np.linalg.svd(np.array(lines))
    v = vt[-1]
    if abs(v[2]) < 1e-9:
        return None
    return v[:2] / v[2]


def direction(v):
    return math.degrees(math.atan2(v[0] - XC, YB - v[1]))


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    table, pred_dir, gt_dir = sys.argv[1:]
    stats = {True: ([], []), False: ([], [])}
    misses = v_right = 0
    for r in csv.DictReader(open(table)):
        stem = r["image"].rsplit(".", 1)[0]
        if abs(float(r["gt_theta"])) > 15:
            continue
        gt = json.load(open(f"{gt_dir}/{stem}.json"))
        pred = json.load(open(f"{pred_dir}/{stem}.json"))
        vp = pred.get("vanishing_point")
        if not gt["center"] or not pred.get("center") or not vp:
            continue
        ok = r["detected"] == "True" and float(r["d_theta"]) <= 5 and float(r["d_bottom"]) <= 20
        if len(gt["rows"]) >= 3:
            g = meet(gt["rows"])
            if g is not None and -3000 < g[1] < 200 and vp[1] < YB:
                stats[ok][0].append(abs(direction(vp) - direction(g)))
                stats[ok][1].append(abs(math.log((YB - g[1]) / (YB - vp[1]))))
        if not ok:
            misses += 1
            c = gt["center"]
            gb = x_at(c, YB)
            label = math.degrees(math.atan((gb - x_at(c, 0)) / YB))
            through_v = math.degrees(math.atan((gb - vp[0]) / (YB - vp[1])))
            v_right += abs(through_v - label) < 2
    for ok, name in ((True, "right"), (False, "missed")):
        d, lr = stats[ok]
        if d:
            print(f"{name:7s} {len(d):4d} images: V's direction off by {np.median(d):.2f} deg (median), "
                  f"its distance by {100 * (math.exp(np.median(lr)) - 1):.1f} %")
    print(f"misses: {misses}; the line from the detected V to the labelled bottom crossing within 2 deg of the "
          f"label: {v_right}")


if __name__ == "__main__":
    main()
