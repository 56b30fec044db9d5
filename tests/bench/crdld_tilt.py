#!/usr/bin/env python3
"""Where the centre row goes wrong by how far the labelled centre row leans (session 20).

    python3 tests/bench/crdld_tilt.py TABLE.csv [TABLE2.csv ...] [--plants ../shared/data/crdld-train
        [--nets /tmp/s0_b{b}.bin /tmp/s1_b{b}.bin]]

Each TABLE is crdld_eval.py's per-image table (`--per-image`). For the upright images (|gt angle| <= 15°),
binned by the labelled centre row's angle θ (positive: the row runs down to the right), it prints the count,
success@(5°, 20 px) (also for |θ| > 5° against the rest), and the medians of the signed bottom error
x_pred(511) − x_gt(511) and the signed angle error θ_pred − θ_gt (both of images within 60 px at the bottom,
so wrong rows do not swamp the median).

With `--plants DATA`, it also prints, per bin and band of image rows, where the green plants lie around the
labelled line: the median over the images of the ExG-weighted (2G − R − B above 15, on 4 × 4 px cells) median
x offset of the cells within ±40 px of the label, in px, positive to the right; with `--nets P [P ...]` the
same for the row probability of those nets ({b} in a pattern stands for the image's block, so each image is
seen by the fold nets that have not seen it). That says whether the label, the net or the line fit sits off
the plants. Needs numpy (and opencv-python-headless for --plants, torch for --nets).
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


def around_label(path, data, nets=None):
    """Per lean bin and band of image rows, the median over images of the weighted median x offset (px, + right)
    of the evidence around the labelled line, within ±40 px of it: the ExG of the cells, and with `nets`
    (patterns with {b} for the image's block) the row probability of those nets, logits averaged."""
    import sys

    import cv2

    all_rows = list(csv.DictReader(open(path)))
    rows = [r for r in all_rows if abs(num(r, "gt_theta")) <= 15]
    loaded = {}
    if nets:
        import os

        import torch

        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from rownet_vs_torch import load

        torch.set_num_threads(2)

    def net_probability(cells, block):
        if block not in loaded:
            loaded[block] = []
            for pattern in nets:
                f = pattern.replace("{b}", str(block))
                try:
                    loaded[block].append(load(f))
                except (OSError, AssertionError, ValueError) as e:
                    sys.exit(f"{f}: not a rownet weight file ({e})")
            if len({n.normalise for n in loaded[block]}) != 1:
                sys.exit(f"--nets {' '.join(nets)}: the nets see different inputs (RWN1 and RWN2)")
            if any(n.fine for n in loaded[block]):
                sys.exit(f"--nets {' '.join(nets)}: an RWN4 net (sub-cells); this script feeds 4 px cells only")
        x = torch.tensor(cells / 255.0 - 0.5).permute(2, 0, 1)[None].contiguous()
        if loaded[block][0].normalise:  # RWN2: each colour over its image mean, minus 1, as rownet_vs_torch.py
            x = (x + 0.5) / (x + 0.5).mean((2, 3), keepdim=True).clamp(min=1e-3) - 1
        with torch.no_grad():
            return torch.sigmoid(sum(n(x) for n in loaded[block]) / len(loaded[block]))[0, 0].numpy()

    kinds = ["ExG"] + (["net"] if nets else [])
    out = {(kind, lo): [[] for _ in BANDS] for kind in kinds for lo, _ in BINS}
    for r in rows:
        th = num(r, "gt_theta")
        lo = next((lo for lo, hi in BINS if lo < th <= hi), None)
        if lo is None:  # θ = −15° exactly: outside the half-open bins, as in tilt_table
            continue
        img = f"{data}/image/{r['image']}.jpg"
        bgr = cv2.imread(img)
        if bgr is None:
            sys.exit(f"{img}: cannot be read (--plants names the directory that holds image/ and label/)")
        h, w = bgr.shape[:2]
        if (h, w) != (512, 512):
            sys.exit(f"{img}: {w} x {h}; the labels' frame is 512 x 512 (CRDLD images)")
        cells = bgr[: h // 4 * 4, : w // 4 * 4, ::-1].astype(np.float32).reshape(h // 4, 4, w // 4, 4, 3).mean((1, 3))
        evidence = {"ExG": np.clip(2 * cells[..., 1] - cells[..., 0] - cells[..., 2] - 15, 0, None)}
        if nets:
            evidence["net"] = net_probability(cells, int(r["image"]) * 4 // len(all_rows))
        a = math.tan(math.radians(th))
        x0 = num(r, "gt_x_bottom") - a * 511
        for kind, m in evidence.items():
            for k, (y0, y1) in enumerate(BANDS):
                xs, ws = [], []
                for j in range(y0 // 4, min(y1 // 4, m.shape[0])):
                    gx = (a * (4 * j + 1.5) + x0 - 1.5) / 4
                    i0, i1 = int(round(gx)) - 10, int(round(gx)) + 11
                    if i0 < 0 or i1 > m.shape[1]:
                        continue
                    xs.append((np.arange(i0, i1) - gx) * 4)
                    ws.append(m[j, i0:i1])
                if ws and np.sum(ws) > 0:
                    xs, ws = np.concatenate(xs), np.concatenate(ws)
                    order = np.argsort(xs)
                    cum = np.cumsum(ws[order])
                    out[(kind, lo)][k].append(float(xs[order][np.searchsorted(cum, cum[-1] / 2)]))
    for kind in kinds:
        print(f"{kind} around the label ({data}): median over images of the weighted median offset within ±40 px"
              " (px, + right), by band of image rows:")
        print("  gt angle (°)   " + "  ".join(f"y {a:3d}-{b:3d}" for a, b in BANDS))
        for lo, hi in BINS:
            bands = out[(kind, lo)]
            if any(bands):
                line = "  ".join(f"{np.median(v):+9.2f}" if v else "        -" for v in bands)
                print(f"  ({lo:3d}, {hi:3d}]   {line}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("tables", nargs="+")
    ap.add_argument("--plants", metavar="DATA", help="the image/ and label/ directory of the tables' images")
    ap.add_argument("--nets", metavar="PATTERN", nargs="+",
                    help="with --plants: weight files of the learned evidence, {b} standing for the image's block "
                         "(i * 4 // n), e.g. /tmp/s0_b{b}.bin /tmp/s1_b{b}.bin (the folds of crdld_cv.py's "
                         "docstring)")
    a = ap.parse_args()
    for t in a.tables:
        tilt_table(t)
    if a.nets and not a.plants:
        ap.error("--nets needs --plants DATA (the images)")
    if a.plants:
        around_label(a.tables[0], a.plants, a.nets)


if __name__ == "__main__":
    main()
