#!/usr/bin/env python3
"""Success@(5 deg, 20 px) on the hardest CRDLD images, for several detectors, from crdld_eval.py --per-image CSVs.

The training split carries no field-condition labels (the evaluator's categories exist only for the unet250 and
v2test500 splits), so the hard subsets are measured from the images themselves, the same way for every
detector:
  * small crops:  the quarter of images with the least plant cover (ExG > 20 on 4x4 cells);
  * dense cover:  the quarter with the most (large crops and dense weed: rows merge, weeds between them);
  * shadows:      images where more than 15 % of the pixels are dark (grey < 50) next to bright soil
                  (grey > 150 on another 15 %): hard shadow edges.

    python3 tests/bench/crdld_hard.py [--half even|odd] NAME=per_image.csv [NAME=per_image.csv ...]

`--half odd` keeps the validation half only (odd indices; the quarters are still those of the whole split), the
part no choice of the detector and no training of the learned evidence has seen.
"""
import csv
import os
import sys

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
IMAGES = os.path.join(HERE, "../../../shared/data/crdld-train/image")


def features(stem):
    im = cv2.imread(os.path.join(IMAGES, stem + ".jpg")).astype(np.int32)
    b, g, r = im[:, :, 0], im[:, :, 1], im[:, :, 2]
    h, w = g.shape
    exg = (2 * g - r - b)[: h // 4 * 4, : w // 4 * 4].reshape(h // 4, 4, w // 4, 4).mean(axis=(1, 3))
    grey = (r + g + b) / 3
    return (exg > 20).mean(), (grey < 50).mean(), (grey > 150).mean()


def ok(row):
    try:
        return row["detected"] == "True" and float(row["d_theta"]) <= 5 and float(row["d_bottom"]) <= 20
    except ValueError:
        return False


def main():
    args = sys.argv[1:]
    half = None
    if args[:1] == ["--half"]:
        if len(args) < 2 or args[1] not in ("even", "odd"):
            sys.exit("--half takes even or odd")
        half, args = args[1], args[2:]
    runs = [a.split("=", 1) for a in args]
    if not runs or any(len(r) != 2 for r in runs):
        sys.exit(__doc__)
    tables = {name: {r["image"]: r for r in csv.DictReader(open(path))} for name, path in runs}
    stems = sorted(next(iter(tables.values())), key=int)
    feats = {s: features(s) for s in stems}
    cover = np.array([feats[s][0] for s in stems])
    lo, hi = np.percentile(cover, [25, 75])
    groups = {
        "all": stems,
        "small crops (least cover, 1/4)": [s for s in stems if feats[s][0] <= lo],
        "dense cover (most cover, 1/4)": [s for s in stems if feats[s][0] >= hi],
        "shadows (dark and bright soil)": [s for s in stems if feats[s][1] > 0.15 and feats[s][2] > 0.15],
    }
    if half is not None:
        parity = 1 if half == "odd" else 0
        groups = {g: [s for s in m if int(s) % 2 == parity] for g, m in groups.items()}
    print("| images | n | " + " | ".join(name for name, _ in runs) + " |")
    print("|---|---|" + "---|" * len(runs))
    for g, members in groups.items():
        cells = [f"{100 * np.mean([ok(tables[name][s]) for s in members]):.1f} %" if members else "-"
                 for name, _ in runs]
        print(f"| {g} | {len(members)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
