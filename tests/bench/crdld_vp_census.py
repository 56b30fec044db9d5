#!/usr/bin/env python3
"""Diagnostic: why our detector fails on the upright CRDLD images, split into the vanishing point and the rest.

    cargo build --release -p rowpilot && cargo build --release -p rowpilot-vision --example vpdebug
    python3 tests/bench/crdld_vp_census.py [--bin target/release/rowpilot] [--vpdebug target/release/examples/vpdebug]

Runs `rowpilot detect` on the split (outputs in a temporary directory), scores it with the evaluator, and for
every upright image (|centre row| <= 15 deg) that fails success@(5 deg, 20 px) compares our V with the labels'
V (least squares through the labelled rows of >= 80 px, as `oracle_vp_comb.py`):
  * V right (the rays from both V's to the bottom corners and centre within 3 deg): the second stage failed;
    a wrong row if the bottom crossing is off by more than half the labels' spacing there, else the crossing;
  * V wrong: a search failure if our score is higher at the labels' V (by > 2 %: the search missed a better
    point), else a score failure (the score prefers the wrong V).
Needs numpy and opencv-python-headless (for the evaluator) and the data in ../shared.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from oracle_vp_comb import DATA, EVAL, true_vp, x_at  # noqa: E402


def ray_angle(v, bx):
    return math.degrees(math.atan2(bx - v[0], 511 - v[1]))


def v_diff(a, b):
    """Largest difference of the rays from two V's to the bottom row's corners and centre (deg)."""
    return max(abs(ray_angle(a, bx) - ray_angle(b, bx)) for bx in (0.0, 255.5, 511.0))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/rowpilot")
    ap.add_argument("--vpdebug", default="target/release/examples/vpdebug")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        pred, gt = os.path.join(tmp, "pred"), os.path.join(tmp, "gt")
        os.makedirs(pred)
        subprocess.run([a.bin, "detect", os.path.join(DATA, "image"), "--out", pred], check=True,
                       stdout=subprocess.DEVNULL)
        per = os.path.join(tmp, "per_image.csv")
        subprocess.run([sys.executable, EVAL, "--labels", os.path.join(DATA, "label"), "--pred", pred,
                        "--split", "none", "--per-image", per, "--dump-gt", gt], check=True,
                       stdout=subprocess.DEVNULL)
        fails, n_up = [], 0
        for r in csv.DictReader(open(per)):
            if not r["gt_theta"] or abs(float(r["gt_theta"])) > 15:
                continue
            n_up += 1
            if not (r["d_theta"] and float(r["d_theta"]) <= 5 and float(r["d_bottom"]) <= 20):
                fails.append(r)
        jobs, labels = [], {}
        for r in fails:
            g = json.load(open(os.path.join(gt, r["image"] + ".json")))
            v = true_vp(g["rows"])
            if v is not None:
                img = os.path.join(DATA, "image", r["image"] + ".jpg")
                jobs.append(f"{img} {v[0]} {v[1]}")
                labels[img] = (r, g, v)
        lst = os.path.join(tmp, "jobs.txt")
        open(lst, "w").write("\n".join(jobs) + "\n")
        out = subprocess.run([a.vpdebug, "--list", lst], check=True, capture_output=True, text=True).stdout
    census = {k: [] for k in ("no V (detector)", "no V (labels)", "V right, wrong row", "V right, crossing off",
                              "V wrong, search", "V wrong, score")}
    census["no V (labels)"] = [r["image"] for r in fails if os.path.join(DATA, "image", r["image"] + ".jpg")
                               not in labels]
    for line in out.splitlines():
        img, fx, fy, s_found, s_given = line.split()
        r, g, v = labels[img]
        if fx == "-":
            census["no V (detector)"].append(r["image"])
            continue
        ours = (float(fx), float(fy))
        if v_diff(ours, v) < 3.0:
            c = x_at(g["center"], 511)
            others = sorted(abs(x_at(l, 511) - c) for l in g["rows"] if abs(x_at(l, 511) - c) > 5)
            spacing = others[0] if others else float("inf")
            k = "V right, wrong row" if float(r["d_bottom"] or "inf") > spacing / 2 else "V right, crossing off"
        else:
            k = "V wrong, search" if float(s_given) > 1.02 * float(s_found) else "V wrong, score"
        census[k].append(r["image"])
    print(f"upright images {n_up}, failures {len(fails)} ({100 * len(fails) / n_up:.1f} points)")
    for k, v in census.items():
        print(f"  {k:24s} {len(v):4d}  ({100 * len(v) / n_up:4.1f} points)  {' '.join(v[:12])}"
              + (" ..." if len(v) > 12 else ""))


if __name__ == "__main__":
    main()
