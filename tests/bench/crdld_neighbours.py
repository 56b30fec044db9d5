#!/usr/bin/env python3
"""How far apart in index are CRDLD images that look alike? (Why the vision journal's cross-validation also uses
blocked folds.)

For every image, the nearest other image by the L1 distance of its HSV colour histogram (12 x 8 x 8 bins, on a
128 x 128 area-downscaled copy); prints the share of images whose nearest neighbour lies within 5, 20 and 100
indices. If the images were in random order, about 10 / 40 / 200 of 749 (1.3 / 5.3 / 27 %) would.

    python3 tests/bench/crdld_neighbours.py ../shared/data/crdld-train

Needs numpy and opencv-python-headless.
"""
import os
import sys

import cv2
import numpy as np


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    folder = os.path.join(sys.argv[1], "image")
    names = sorted((f for f in os.listdir(folder) if f.endswith(".jpg")), key=lambda f: int(f[:-4]))
    if len(names) < 2:
        sys.exit(f"{folder}: fewer than two images")
    hists = []
    for f in names:
        im = cv2.imread(os.path.join(folder, f))
        if im is None:
            sys.exit(f"{folder}/{f}: not readable")
        hsv = cv2.cvtColor(cv2.resize(im, (128, 128), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2HSV)
        h = cv2.calcHist([hsv], [0, 1, 2], None, [12, 8, 8], [0, 180, 0, 256, 0, 256]).ravel()
        hists.append(h / h.sum())
    h = np.array(hists)
    d = np.abs(h[:, None, :] - h[None, :, :]).sum(-1)
    np.fill_diagonal(d, np.inf)
    idx = np.array([int(f[:-4]) for f in names])
    gap = np.abs(idx[d.argmin(1)] - idx)
    print(f"{len(names)} images; nearest neighbour in colour: median index gap {np.median(gap):.0f}")
    for k in (5, 20, 100):
        print(f"  within {k:3d} indices: {100 * np.mean(gap <= k):5.1f} %")


if __name__ == "__main__":
    main()
