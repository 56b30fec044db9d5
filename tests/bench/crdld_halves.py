#!/usr/bin/env python3
"""Success@(5°, 20 px) on the two fixed halves of the CRDLD training split, from crdld_eval.py --per-image.

The even-indexed images are the tuning half, the odd-indexed ones the validation half (the issue asks to keep a
validation part; tune only on the even half from now on). Also splits the images by |gt angle| (upright crops
vs the ±45° rotated augmentations), which is where the detector is weakest, and last how the upright misses
miss (the angle, the bottom crossing or both; crates/rowpilot-vision/JOURNAL.md, session 22).

    python3 tests/bench/crdld_halves.py per_image.csv
"""
import csv
import sys


def ok(r):
    if r["detected"] != "True" or r["d_theta"] in ("", "nan") or r["d_bottom"] in ("", "nan"):
        return False
    return float(r["d_theta"]) <= 5.0 and float(r["d_bottom"]) <= 20.0


def rate(rows):
    return 100.0 * sum(ok(r) for r in rows) / max(1, len(rows)), len(rows)


rows = list(csv.DictReader(open(sys.argv[1])))
groups = {
    "all": rows,
    "tuning half (even index)": [r for r in rows if int(r["image"]) % 2 == 0],
    "validation half (odd index)": [r for r in rows if int(r["image"]) % 2 == 1],
    "upright (|gt angle| <= 15°)": [r for r in rows if r["gt_theta"] not in ("", "nan") and abs(float(r["gt_theta"])) <= 15],
    "rotated (|gt angle| > 15°)": [r for r in rows if r["gt_theta"] not in ("", "nan") and abs(float(r["gt_theta"])) > 15],
}
# The upright crops of each half: the learned evidence was trained on the even half, so its upright score mixes
# images it was trained on; the odd half's is the one to compare.
upright = groups["upright (|gt angle| <= 15°)"]
groups["upright, tuning half"] = [r for r in upright if int(r["image"]) % 2 == 0]
groups["upright, validation half"] = [r for r in upright if int(r["image"]) % 2 == 1]
# Quarters (i % 4), for the data-scaling check of the learned evidence (train_rownet.py --leave-out-quarter).
for q in range(4):
    groups[f"quarter {q} (i % 4 == {q})"] = [r for r in rows if int(r["image"]) % 4 == q]
    groups[f"upright, quarter {q}"] = [r for r in upright if int(r["image"]) % 4 == q]
# Contiguous blocks of indices (train_rownet.py --leave-out-block): neighbouring images often share a field.
for b in range(4):
    groups[f"block {b} (i * 4 // n == {b})"] = [r for r in rows if int(r["image"]) * 4 // len(rows) == b]
for name, g in groups.items():
    p, n = rate(g)
    print(f"{name:32s} {p:5.1f} %  ({n} images)")

# How the upright images are missed: the angle (> 5°), the bottom crossing (> 20 px) or both, and how many of
# the bottom-only misses are still within 10 px at the top of the image (the line pivots about its far end).
def num(r, k):
    return float(r[k]) if r[k] not in ("", "nan") else None


missed = [r for r in upright if not ok(r)]
found = [r for r in missed
         if r["detected"] == "True" and num(r, "d_theta") is not None and num(r, "d_bottom") is not None]
bottom = [r for r in found if num(r, "d_theta") <= 5.0]
angle = [r for r in found if num(r, "d_bottom") <= 20.0]
top = sum(1 for r in bottom if num(r, "d_top") is not None and num(r, "d_top") < 10.0)
print(f"upright misses: {len(missed)} of {len(upright)}: bottom crossing only {len(bottom)} ({top} within 10 px at "
      f"the top), angle only {len(angle)}, both {len(found) - len(bottom) - len(angle)}, "
      f"no centre row {len(missed) - len(found)}")
