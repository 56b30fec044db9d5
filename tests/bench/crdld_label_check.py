#!/usr/bin/env python3
"""Diagnostic: how much of our CRDLD score the evaluator's line tracer moves, by re-tracing the labels.

The evaluator traces the label images' lines bottom-up and picks the centre row from the traced tracks. Where a
labelled row straight ahead and a diagonal one meet far away (at the vanishing point, near the top), it can
return one track for both and the centre row becomes the diagonal line (seen on images 61, 73, 103, 109, 190,
406: the straight-ahead line is in the label image, not in the tracks). This script re-traces each label image
in its lower half only (y >= 256 of 512), where the lines are apart: every connected run of label pixels of at
least 60 px spanning 40 rows and reaching the bottom quarter (y >= 383, the evaluator's rule) is a row, fitted
by least squares x(y); the centre row is the one crossing the bottom image row nearest the centre (the rule
again). It prints how often that agrees with the evaluator's centre row (5°, 20 px) and our
success@(5°, 20 px) against both. The evaluator's score is the score; this only says how much of the
difference to 100 % is the tracer (a lower-half fit has its own errors: a bent label line, say).

    python3 tests/bench/crdld_label_check.py PRED_DIR GT_DIR
PRED_DIR: `rowpilot detect` output; GT_DIR: the evaluator's `--dump-gt` output (its traced rows and centre).
Needs numpy and opencv-python-headless; the labels in ../shared/data/crdld-train/label.
"""
import json
import sys
from pathlib import Path

import cv2
import numpy as np

LABELS = Path("../shared/data/crdld-train/label")


def bottom_and_angle(seg):
    """(x at the bottom row y = 511, angle from the vertical in degrees) of a segment [x1, y1, x2, y2]."""
    x1, y1, x2, y2 = seg[:4]
    if y1 == y2:
        return None
    b = (x2 - x1) / (y2 - y1)
    return x1 + b * (511 - y1), float(np.degrees(np.arctan(b)))


def retrace(label_path):
    lab = cv2.imread(str(label_path), cv2.IMREAD_GRAYSCALE)
    if lab is None:
        return None
    lab = cv2.resize(lab, (512, 512), interpolation=cv2.INTER_NEAREST)
    mask = (lab > 128).astype(np.uint8)
    mask[:256] = 0
    n, comp = cv2.connectedComponents(mask)
    best = None
    for k in range(1, n):
        ys, xs = np.nonzero(comp == k)
        if len(ys) < 60 or ys.max() < 383 or ys.max() - ys.min() < 40:
            continue
        a = np.vstack([ys - 511.0, np.ones(len(ys))]).T
        slope, x_bottom = np.linalg.lstsq(a, xs.astype(float), rcond=None)[0]
        row = (x_bottom, float(np.degrees(np.arctan(slope))))
        if best is None or abs(row[0] - 255.5) < abs(best[0] - 255.5):
            best = row
    return best


def close(a, b):
    return a is not None and b is not None and abs(a[0] - b[0]) <= 20 and abs(a[1] - b[1]) <= 5


def main():
    pred, gt = Path(sys.argv[1]), Path(sys.argv[2])
    n = agree = ok_eval = ok_re = 0
    gained, lost = [], []
    for g in sorted(gt.glob("*.json"), key=lambda p: int(p.stem) if p.stem.isdigit() else p.stem):
        ev = json.loads(g.read_text()).get("center")
        if ev is None:
            continue
        n += 1
        ev = bottom_and_angle(ev)
        re = retrace(LABELS / f"{g.stem}.jpg") or ev
        agree += close(ev, re)
        p = pred / g.name
        ours = json.loads(p.read_text()).get("center") if p.exists() else None
        ours = bottom_and_angle(ours) if ours else None
        a, b = close(ours, ev), close(ours, re)
        ok_eval += a
        ok_re += b
        if b and not a:
            gained.append(g.stem)
        if a and not b:
            lost.append(g.stem)
    print(f"{n} images with a centre row; the re-traced centre row agrees with the evaluator's in {agree} "
          f"({100 * agree / n:.1f} %)")
    print(f"ours: {100 * ok_eval / n:.1f} % against the evaluator's centre rows, "
          f"{100 * ok_re / n:.1f} % against the re-traced ones")
    print(f"right only against the re-traced rows: {len(gained)}: {' '.join(gained)}")
    print(f"right only against the evaluator's rows: {len(lost)}: {' '.join(lost)}")


if __name__ == "__main__":
    main()
