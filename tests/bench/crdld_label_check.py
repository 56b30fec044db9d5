#!/usr/bin/env python3
"""Diagnostic: failures of `rowpilot detect` on CRDLD whose centre line runs along a labelled row anyway.

The evaluator traces the label images' lines and picks the centre row from the traced tracks; where two
labelled lines meet (e.g. a row straight ahead and a diagonal one that start at the same point far away) the
tracer can return one track for both, and the image's centre row becomes the other line. This script reads the
label images directly: for each image it samples our centre line over the lower part of the image (y >= 300 of
512) and counts the samples that fall on label pixels (within 2 px). A failure with >= 80 % of its samples on a
labelled line, crossing the bottom image row more than 20 px nearer the centre than the evaluator's centre row,
is listed: by the evaluator's own rule our row should have been the centre row. (Thin lines make this
conservative: it misses some, e.g. image 73.)

    python3 tests/bench/crdld_label_check.py PRED_DIR   (PRED_DIR: `rowpilot detect` output with the
                                                          evaluator's --per-image table as PRED_DIR/per_image.csv)
Needs numpy and opencv-python-headless; the labels in ../shared/data/crdld-train/label.
"""
import csv
import json
import sys
from pathlib import Path

import cv2
import numpy as np

LABELS = Path("../shared/data/crdld-train/label")


def success(r):
    return (r["detected"] == "True" and r["d_theta"] not in ("", "nan")
            and float(r["d_theta"]) <= 5 and float(r["d_bottom"]) <= 20)


def coverage(center, label):
    sx, sy = label.shape[1] / 512, label.shape[0] / 512
    x1, y1, x2, y2 = center[:4]
    if y2 == y1:
        return 0.0
    n = hit = 0
    for y in np.arange(300, 511, 4):
        x = x1 + (x2 - x1) * (y - y1) / (y2 - y1)
        if not 0 <= x < 512:
            continue
        n += 1
        lx, ly = int(x * sx), int(y * sy)
        win = label[max(0, ly - 1):ly + 2, max(0, lx - 2):lx + 3]
        hit += int(win.size > 0 and win.max() > 128)
    return hit / n if n else 0.0


def main():
    pred = Path(sys.argv[1])
    rows = list(csv.DictReader(open(pred / "per_image.csv")))
    stats = {True: [0, 0], False: [0, 0]}
    listed = []
    for r in rows:
        p = json.loads((pred / f"{r['image']}.json").read_text())
        label = cv2.imread(str(LABELS / f"{r['image']}.jpg"), cv2.IMREAD_GRAYSCALE)
        if p.get("center") is None or label is None:
            continue
        c = coverage(p["center"], label)
        s = success(r)
        stats[s][0] += 1
        stats[s][1] += c >= 0.8
        # Listed only if our row also crosses the bottom image row nearer the centre than the evaluator's
        # centre row does, by more than the 20 px tolerance: then by the evaluator's own rule the centre row
        # would have been ours.
        nearer = r["gt_x_bottom"] not in ("", "nan") and r["pred_x_bottom"] not in ("", "nan") and (
            abs(float(r["pred_x_bottom"]) - 255.5) + 20 < abs(float(r["gt_x_bottom"]) - 255.5))
        if not s and c >= 0.8 and nearer:
            listed.append(r["image"])
    for s, name in [(True, "successes"), (False, "failures")]:
        print(f"{name}: {stats[s][0]} with a centre row, {stats[s][1]} of them on a labelled line (>= 80 %)")
    print(f"failures on a labelled line > 20 px nearer the centre than the evaluator's centre row: {len(listed)}:",
          " ".join(listed))


if __name__ == "__main__":
    main()
