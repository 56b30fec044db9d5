#!/usr/bin/env python3
"""Diagnostic: the centre row's bottom crossing blended between two detections of the same images that share V.

    python3 tests/bench/crdld_blend.py A B OUT W [--gate PX]

A and B are `rowpilot detect` output folders (`N.json` per image, with "vanishing_point"), or patterns with
`{b}` (the image's block, i * 4 // 750) or `{q}` (its quarter, i % 4) for cross-validated folds, one folder per
fold. Where both have a centre row through the same V (as `exg_center = 0` and `exg_center = F` do: the option
moves only the bottom crossing), OUT/N.json is A's with the centre row through V and (1 - W) x_A + W x_B on
the bottom image row (only where |x_B - x_A| <= PX with --gate); elsewhere A's. Images whose fold folder is
missing are skipped. Score OUT with `crdld_eval.py --per-image` and `crdld_halves.py`.

Session 25 (crates/rowpilot-vision/JOURNAL.md): W = 0.5 between the default with `exg_center` 0 and 0.17 scored 71.3 % (upright 78.8 %)
on the four blocked folds against 70.0 / 70.7 % for W = 0 / 1, and 71.8 % (upright 78.8 %) on interleaved
quarters 0 and 1 against 72.1 / 70.2 %.
"""
import argparse
import json
import os


def folder(pattern, i, n):
    return pattern.replace("{b}", str(i * 4 // n)).replace("{q}", str(i % 4))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("out")
    ap.add_argument("w", type=float)
    ap.add_argument("--gate", type=float, default=float("inf"), metavar="PX")
    ap.add_argument("--n", type=int, default=750, help="images in the split (for {b})")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    blended = kept = 0
    for i in range(a.n):
        da, db = folder(a.a, i, a.n), folder(a.b, i, a.n)
        pa, pb = os.path.join(da, f"{i}.json"), os.path.join(db, f"{i}.json")
        if not (os.path.exists(pa) and os.path.exists(pb)):
            continue
        with open(pa) as f:
            ja = json.load(f)
        with open(pb) as f:
            jb = json.load(f)
        ca, cb = ja.get("center"), jb.get("center")
        va, vb = ja.get("vanishing_point"), jb.get("vanishing_point")
        if ca and cb and va and vb and max(abs(va[0] - vb[0]), abs(va[1] - vb[1])) < 1e-6 \
                and abs(ca[1] - cb[1]) < 1e-9 and abs(cb[0] - ca[0]) <= a.gate:
            ja["center"] = [(1 - a.w) * ca[0] + a.w * cb[0], ca[1], va[0], va[1]]
            blended += 1
        else:
            kept += 1
        with open(os.path.join(a.out, f"{i}.json"), "w") as f:
            json.dump(ja, f)
    print(f"{blended} centre rows blended, {kept} kept as in A")


if __name__ == "__main__":
    main()
