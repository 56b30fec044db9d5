#!/usr/bin/env python3
"""The thesis pipeline in OpenCV (the yardstick) and in rowpilot, on the same frames, in one run.

Usage: python3 tests/bench/vs_opencv.py FRAME... [--runs N] [--rowpilot target/release/rowpilot]
Needs numpy and opencv-python-headless (measurement tooling only; the product has no OpenCV).

Each frame is resized to 640x480 (nearest). OpenCV and rowpilot alternate --rounds times (default 3); each
stage's best round counts, for both alike (the machine's speed drifts). OpenCV stages: warpPerspective (the same homography as
`rowpilot bench-vision`, output -> input), cvtColor BGR->HSV + calcBackProject of a 30x32 H-S histogram of the
frame's excess-green pixels, Otsu threshold, 5x5 morphological close, HoughLinesP (rho 1, theta 1 deg,
threshold 50, minLineLength 50, maxLineGap 10). Median of N runs per frame, mean over frames, ms.
Then `rowpilot bench-vision` on the same frames; the table shows both and the speed-up (OpenCV / ours).
"""
import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

WARP = np.array([0.8, -0.35, 190.0, 0.0, 0.55, 215.0, 0.0, -0.0009, 1.0]).reshape(3, 3)


def opencv_stages(bgr, runs):
    b, g, r = [bgr[:, :, i].astype(np.int32) for i in range(3)]
    exg = np.clip(2 * g - r - b + 128, 0, 255).astype(np.uint8)
    t, _ = cv2.threshold(exg, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    mask = (exg > max(t, 138)).astype(np.uint8) * 255
    hsv0 = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    hist = cv2.calcHist([hsv0], [0, 1], mask, [30, 32], [0, 180, 0, 256])
    cv2.normalize(hist, hist, 0, 255, cv2.NORM_MINMAX)
    kernel = np.ones((5, 5), np.uint8)
    per = {k: [] for k in ["warp", "hsv_backproject", "threshold", "close", "hough_p"]}
    for k in range(runs + 1):
        t0 = time.perf_counter()
        warped = cv2.warpPerspective(bgr, WARP, (640, 480), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
        t1 = time.perf_counter()
        hsv = cv2.cvtColor(warped, cv2.COLOR_BGR2HSV)
        bp = cv2.calcBackProject([hsv], [0, 1], hist, [0, 180, 0, 256], 1)
        t2 = time.perf_counter()
        _, binary = cv2.threshold(bp, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        t3 = time.perf_counter()
        closed = cv2.morphologyEx(binary, cv2.MORPH_CLOSE, kernel)
        t4 = time.perf_counter()
        cv2.HoughLinesP(closed, 1, np.pi / 180, 50, minLineLength=50, maxLineGap=10)
        t5 = time.perf_counter()
        if k > 0:
            for name, a, c in [("warp", t0, t1), ("hsv_backproject", t1, t2), ("threshold", t2, t3),
                               ("close", t3, t4), ("hough_p", t4, t5)]:
                per[name].append((c - a) * 1e3)
    return {k: float(np.median(v)) for k, v in per.items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("frames", nargs="+")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--rowpilot", default="target/release/rowpilot")
    ap.add_argument("--rounds", type=int, default=3,
                    help="alternate OpenCV and rowpilot this many times; each stage's best round counts")
    a = ap.parse_args()
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as d:
        paths, frames = [], []
        for i, f in enumerate(a.frames):
            bgr = cv2.imread(f)
            if bgr is None:
                sys.exit(f"{f}: cannot read")
            bgr = cv2.resize(bgr, (640, 480), interpolation=cv2.INTER_NEAREST)
            p = Path(d) / f"{i}.png"
            cv2.imwrite(str(p), bgr)
            paths.append(str(p))
            frames.append(bgr)
        # A shared machine's speed drifts over seconds: alternate the two, and keep for each stage the best of
        # the rounds (each a mean over frames of medians over runs) for both sides alike.
        cv_rounds, our_rounds = [], []
        for _ in range(max(1, a.rounds)):
            cv = [opencv_stages(bgr, a.runs) for bgr in frames]
            cv_rounds.append({k: float(np.mean([c[k] for c in cv])) for k in cv[0]})
            out = subprocess.run([a.rowpilot, "bench-vision", "--runs", str(a.runs), *paths],
                                 check=True, capture_output=True, text=True).stdout
            our_rounds.append(json.loads(out))
    cvm = {k: min(r[k] for r in cv_rounds) for k in cv_rounds[0]}
    ours = {k: min(r[k] for r in our_rounds) for k in our_rounds[0]}
    print(f"{'stage':<18}{'OpenCV ms':>11}{'rowpilot ms':>13}{'speed-up':>10}")
    for k in cvm:
        print(f"{k:<18}{cvm[k]:>11.3f}{ours[k]:>13.3f}{cvm[k] / ours[k]:>9.2f}x")
    total_cv = sum(cvm.values())
    total_ours = sum(ours[k] for k in cvm)
    print(f"{'thesis pipeline':<18}{total_cv:>11.3f}{total_ours:>13.3f}{total_cv / total_ours:>9.2f}x")
    print(f"{'rowpilot ours':<18}{'':>11}{ours['ours_total']:>13.3f}{total_cv / ours['ours_total']:>9.2f}x"
          "  (our whole detector against OpenCV's thesis pipeline)")
    if "ours_learned_total" in ours:
        ol = ours["ours_learned_total"]
        print(f"{'ours, learned':<18}{'':>11}{ol:>13.3f}{total_cv / ol:>9.2f}x"
              "  (the net alone; the default on photos runs it where ExG is weak)")
    if "ours_horizon_total" in ours:
        oh = ours["ours_horizon_total"]
        print(f"{'ours, on horizon':<18}{'':>11}{oh:>13.3f}{total_cv / oh:>9.2f}x"
              "  (the robot's path: V on the camera's horizon; here each frame's row through its V)")
    if "hsv_backproject_lut" in ours:
        lut = ours["hsv_backproject_lut"]
        print(f"{'backproject, LUT':<18}{cvm['hsv_backproject']:>11.3f}{lut:>13.3f}{cvm['hsv_backproject'] / lut:>9.2f}x"
              "  (RGB 6-bit lookup table, approximate: not in the pipeline total)")


if __name__ == "__main__":
    main()
