#!/usr/bin/env python3
"""Diagnostic: how good is the vanishing-point detector's second stage if the vanishing point were known?

Dumps the CRDLD ground truth with the shared evaluator, intersects each image's ground-truth rows (SVD) to get
the true vanishing point, then repeats the detector's second stage in numpy (ExG on 4x4 cells, Otsu, bottom-row
intercept histogram, peaks, centre pick) and scores the centre row with the evaluator's success@(5deg, 20px).
Usage: python3 tests/bench/oracle_vp.py   (numpy + opencv-python-headless; the data in ../shared)
"""
import glob
import json
import os
import subprocess
import sys
import tempfile

import cv2
import numpy as np

DATA = "../shared/data/crdld-train"


def main():
    gtdir = tempfile.mkdtemp()
    empty = tempfile.mkdtemp()
    subprocess.run([sys.executable, "../shared/bench/crdld_eval.py", "--labels", f"{DATA}/label", "--pred", empty,
                    "--split", "none", "--dump-gt", gtdir], check=True, capture_output=True)
    ok = n = 0
    for f in sorted(glob.glob(f"{gtdir}/*.json")):
        i = os.path.basename(f)[:-5]
        gt = json.load(open(f))
        if gt["center"] is None:
            continue
        n += 1
        lines = []
        for s in gt["rows"]:
            x1, y1, x2, y2 = s[:4]
            l = np.cross([x1, y1, 1], [x2, y2, 1])
            lines.append(l / np.linalg.norm(l[:2]))
        if len(lines) < 2:
            continue
        p = np.linalg.svd(np.array(lines))[2][-1]
        if abs(p[2]) < 1e-9:
            continue
        vx, vy = p[:2] / p[2]
        if vy > 400:
            continue
        im = cv2.imread(f"{DATA}/image/{i}.jpg").astype(np.int32)
        b, g, r = im[:, :, 0], im[:, :, 1], im[:, :, 2]
        c = (2 * g - r - b).reshape(128, 4, 128, 4).mean(axis=(1, 3))
        t, _ = cv2.threshold(np.clip(c + 128, 0, 255).astype(np.uint8), 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        t = max(t - 128, 10)
        ys, xs = np.nonzero(c > t)
        w = np.minimum(c[ys, xs] - t, 10)
        X, Y = xs * 4 + 1.5, ys * 4 + 1.5
        k = (Y >= 0.3 * 512) & (Y - vy > 0.02 * (511 - vy))
        X, Y, w = X[k], Y[k], w[k]
        xb = vx + (X - vx) * (511 - vy) / (Y - vy)
        bw = 8
        h, edges = np.histogram(xb, bins=np.arange(-512, 1024 + bw, bw), weights=w)
        hs = np.convolve(h, [1, 4, 6, 4, 1], "same") / 16
        peaks = [j for j in range(3, len(hs) - 3) if hs[j] >= 0.3 * hs.max() and hs[j] == hs[j - 3:j + 4].max()]
        if not peaks:
            continue
        c0 = min((edges[j] + bw / 2 for j in peaks), key=lambda v: abs(v - 255.5))
        x1, y1, x2, y2 = gt["center"][:4]
        gxb = x1 + (511 - y1) * (x2 - x1) / (y2 - y1)
        d = abs(((np.degrees(np.arctan2(x2 - x1, y2 - y1)) - np.degrees(np.arctan2(c0 - vx, 511 - vy))) + 90) % 180 - 90)
        ok += abs(c0 - gxb) <= 20 and d <= 5
    print(f"images {n}: success@(5deg,20px) with the true vanishing point: {100 * ok / n:.1f} %")


if __name__ == "__main__":
    main()
