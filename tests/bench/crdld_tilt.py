#!/usr/bin/env python3
"""Where the centre row goes wrong by how far the labelled centre row leans (session 20).

    python3 tests/bench/crdld_tilt.py TABLE.csv [TABLE2.csv ...] [--plants ../shared/data/crdld-train]

Each TABLE is crdld_eval.py's per-image table (`--per-image`). For the upright images (|gt angle| <= 15°),
binned by the labelled centre row's angle θ (positive: the row runs down to the right), it prints the count,
success@(5°, 20 px) (also for |θ| > 5° against the rest), and the medians of the signed bottom error
x_pred(511) − x_gt(511) and the signed angle error θ_pred − θ_gt (both of images within 60 px at the bottom,
so wrong rows do not swamp the median).

With `--plants DATA`, it also prints, per bin and band of image rows, where the green plants lie around the
labelled line: the ExG-weighted (2G − R − B above 15, on 4 × 4 px cells) mean offset of the cells within
±20 px of the label, in px, positive to the right. That says whether the label or the detector sits off the
plants. Needs numpy (and opencv-python-headless for --plants).
"""
import argparse
import csv
import math

import numpy as np

BINS = [(-15, -2), (-2, 2), (2, 5), (5, 10), (10, 15)]
BANDS = [(0, 128), (128, 256), (256, 384), (384, 448), (448, 512)]


def num(r, k):
    try:
        return float(r[k])
    except (KeyError, ValueError):
        return math.nan


def ok(r):
    return num(r, "d_theta") <= 5 and num(r, "d_bottom") <= 20


def tilt_table(path):
    rows = [r for r in csv.DictReader(open(path)) if abs(num(r, "gt_theta")) <= 15]
    print(f"{path}: {len(rows)} upright images")
    print("  gt angle (°)   images  success  median bottom error (px)  median angle error (°)")
    for lo, hi in BINS:
        g = [r for r in rows if lo < num(r, "gt_theta") <= hi]
        if not g:
            continue
        e = np.array([num(r, "pred_x_bottom") - num(r, "gt_x_bottom") for r in g])
        t = np.array([num(r, "pred_theta") - num(r, "gt_theta") for r in g])
        near = np.abs(e) < 60
        print(f"  ({lo:3d}, {hi:3d}]   {len(g):6d}  {100 * np.mean([ok(r) for r in g]):5.1f} %"
              f"  {np.median(e[near]):+24.1f}  {np.median(t[near]):+22.2f}")
    lean = [r for r in rows if abs(num(r, "gt_theta")) > 5]
    rest = [r for r in rows if abs(num(r, "gt_theta")) <= 5]
    for name, g in (("|gt angle| > 5°", lean), ("|gt angle| <= 5°", rest)):
        if g:
            print(f"  {name:16s} {len(g):4d} images  {100 * np.mean([ok(r) for r in g]):5.1f} %")


def plants(path, data):
    import cv2

    rows = [r for r in csv.DictReader(open(path)) if abs(num(r, "gt_theta")) <= 15]
    print(f"plants around the label ({data}), ExG-weighted mean offset (px, + right) by band of image rows:")
    print("  gt angle (°)   " + "  ".join(f"y {a:3d}-{b:3d}" for a, b in BANDS))
    for lo, hi in BINS:
        g = [r for r in rows if lo < num(r, "gt_theta") <= hi]
        if not g:
            continue
        per_band = [[] for _ in BANDS]
        for r in g:
            bgr = cv2.imread(f"{data}/image/{r['image']}.jpg").astype(np.float32)
            h, w = bgr.shape[:2]
            b, gr, rd = (bgr[: h // 4 * 4, : w // 4 * 4, i].reshape(h // 4, 4, w // 4, 4).mean(axis=(1, 3))
                         for i in range(3))
            weight = np.clip(2 * gr - rd - b - 15, 0, None)
            a = math.tan(math.radians(num(r, "gt_theta")))
            x0 = num(r, "gt_x_bottom") - a * 511
            for k, (y0, y1) in enumerate(BANDS):
                s = sw = 0.0
                for j in range(y0 // 4, min(y1 // 4, weight.shape[0])):
                    gx = (a * (4 * j + 1.5) + x0 - 1.5) / 4
                    i0, i1 = int(round(gx)) - 5, int(round(gx)) + 6
                    if i0 < 0 or i1 > weight.shape[1]:
                        continue
                    ww = weight[j, i0:i1]
                    s += float((ww * (np.arange(i0, i1) - gx) * 4).sum())
                    sw += float(ww.sum())
                if sw > 0:
                    per_band[k].append(s / sw)
        cells = "  ".join(f"{np.mean(v):+9.2f}" if v else "        -" for v in per_band)
        print(f"  ({lo:3d}, {hi:3d}]   {cells}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("tables", nargs="+")
    ap.add_argument("--plants", metavar="DATA", help="the image/ and label/ directory of the tables' images")
    a = ap.parse_args()
    for t in a.tables:
        tilt_table(t)
    if a.plants:
        plants(a.tables[0], a.plants)


if __name__ == "__main__":
    main()
