#!/usr/bin/env python3
"""Diagnostic (session 21): label lines the evaluator's tracer drops, and what our scores are without that.

`../shared/bench/crdld_eval.py` traces each label line bottom-up, one run of white pixels per image row. Where a
line's lowest row is two runs (a JPEG speck splits the 6 px line there: label 1, row 251, runs at x = 55 and
x = 57), each run starts a track; from the next row on both tracks claim the same runs, which the tracer takes
for converging lines, so every point of both is flagged as shared and left out of the fit, and both tracks are
dropped as too short. The line is gone from the ground truth, and the centre row becomes another row (on
label 1 the diagonal one, which crosses the bottom image row at x = 550, outside the image). Session 11 saw
the effect (crates/rowpilot-vision/JOURNAL.md: "label lines the tracer loses") and put it on lines meeting near the top; this is the
mechanism.

This script loads the evaluator, applies one change to a copy of its tracer in memory (where two or more
tracks claim one run and one of them is younger than `--young` rows, they are one line's split end: the
longest keeps the run, the others end), and prints the images whose centre row changes, the rows recovered
and lost, and for each per-image TABLE (the evaluator's `--per-image` output) success@(5°, 20 px) against
both ground truths, overall, upright (|angle| <= 15°) and rotated. The evaluator's score is the score (here
and on the held-out images, which the same tracer scores); this says how much of the gap is the tracer's.

    python3 tests/bench/crdld_twin_tracks.py [--eval ../shared/bench/crdld_eval.py]
        [--labels ../shared/data/crdld-train/label] [--young 6] [TABLE.csv ...]

Needs numpy and opencv-python-headless (the evaluator's own needs).
"""
import argparse
import csv
import importlib.util
import inspect
import sys
from pathlib import Path

import numpy as np

# The two places of the evaluator's `trace_rows` the change hooks into (it refuses to run if they moved).
CLAIM = "            if len(tis) == 1:\n"
TWINS = """            if len(tis) > 1 and min(len(tracks[t]["pts"]) for t in tis) < YOUNG:
                # one line's split end, not converging lines: the longest track keeps the run
                keep = max(tis, key=lambda t: len(tracks[t]["pts"]))
                for t in tis:
                    if t != keep:
                        tracks[t]["ended"] = True
                tis = [keep]
                claims[ri] = tis
"""
AGE = "        for ti, t in enumerate(tracks):\n            if ti not in matched:\n"
END = """        tracks = [dict(t, miss=99, pts=[]) if t.get("ended") else t for t in tracks]
"""


def load_evaluator(path, young):
    """The evaluator as a module, plus `fixed_ground_truth` (its `ground_truth` with the patched tracer)."""
    spec = importlib.util.spec_from_file_location("crdld_eval", path)
    if spec is None or not Path(path).is_file():
        sys.exit(f"crdld_twin_tracks: no evaluator at {path}")
    ev = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ev)
    src = inspect.getsource(ev.trace_rows)
    if src.count(CLAIM) != 1 or src.count(AGE) != 1:
        sys.exit(f"crdld_twin_tracks: {path}: trace_rows is not the one this script patches (its code moved)")
    src = src.replace("def trace_rows(", "def fixed_trace_rows(")
    src = src.replace(CLAIM, TWINS + CLAIM).replace(AGE, END + AGE)
    ns = dict(ev.__dict__, YOUNG=young)
    exec(src, ns)
    fixed_trace = ns["fixed_trace_rows"]

    def fixed_ground_truth(label_path):
        lines = [ev.Line(t) for t in fixed_trace(ev.label_mask(label_path))]
        center, _ = ev.pick_center(lines)
        return lines, center

    return ev, fixed_ground_truth


def same(c1, c2):
    if c1 is None or c2 is None:
        return c1 is None and c2 is None
    return abs(float(c1.x(511)) - float(c2.x(511))) <= 1 and abs(c1.theta - c2.theta) <= 0.5


def ok_against(row, center):
    """success@(5°, 20 px) of a per-image table row's predicted centre against a ground-truth centre line."""
    try:
        th, xb = float(row["pred_theta"]), float(row["pred_x_bottom"])
    except (KeyError, ValueError):
        return False
    if center is None:
        return False
    d = abs(th - center.theta) % 180.0
    return min(d, 180.0 - d) <= 5 and abs(xb - float(center.x(511))) <= 20


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("tables", nargs="*", help="per-image tables of crdld_eval.py (--per-image)")
    ap.add_argument("--eval", default="../shared/bench/crdld_eval.py")
    ap.add_argument("--labels", default="../shared/data/crdld-train/label")
    ap.add_argument("--young", type=int, default=6, help="a track younger than this many rows that shares a run is a twin (6)")
    a = ap.parse_args()
    if a.young < 1:
        ap.error(f"--young {a.young}: must be at least 1")
    ev, fixed_gt = load_evaluator(a.eval, a.young)

    def order(p):
        return (not p.stem.isdigit(), int(p.stem) if p.stem.isdigit() else 0, p.stem)

    labels = sorted(Path(a.labels).glob("*.jpg"), key=order)
    if not labels:
        sys.exit(f"crdld_twin_tracks: no label images (*.jpg) in {a.labels}")
    orig, fixed, changed = {}, {}, []
    recovered = lost = 0
    for p in labels:
        lo, co, _ = ev.ground_truth(str(p))
        lf, cf = fixed_gt(str(p))
        orig[p.stem], fixed[p.stem] = co, cf
        recovered += max(0, len(lf) - len(lo))
        lost += max(0, len(lo) - len(lf))
        if not same(co, cf):
            changed.append(p.stem)
    outside = sum(1 for k in changed if orig[k] is not None and not 0 <= float(orig[k].x(511)) <= 511)
    print(f"{len(labels)} labels: the centre row changes on {len(changed)} ({100 * len(changed) / len(labels):.1f} %); "
          f"on {outside} of those the evaluator's centre row crosses the bottom image row outside the image")
    print(f"rows: {recovered} recovered, {lost} lost (per image, counted against the evaluator's tracks)")
    print("changed:", " ".join(changed))
    for t in a.tables:
        try:
            with open(t, newline="") as f:
                rows = {r["image"]: r for r in csv.DictReader(f)}
        except (OSError, KeyError, csv.Error) as e:
            sys.exit(f"crdld_twin_tracks: {t}: not a per-image table of crdld_eval.py ({e})")
        keys = [k for k in orig if k in rows]
        if not keys:
            sys.exit(f"crdld_twin_tracks: {t}: none of its images has a label in {a.labels}")

        def score(gt):
            okk = np.array([ok_against(rows[k], gt[k]) for k in keys])
            up = np.array([gt[k] is not None and abs(gt[k].theta) <= 15 for k in keys])
            return okk, up

        for name, gt in (("evaluator", orig), ("twin-fixed tracer", fixed)):
            okk, up = score(gt)
            print(f"{t}: {name:17s} all {100 * okk.mean():.1f} %  upright {100 * okk[up].mean():.1f} % "
                  f"({up.sum()})  rotated {100 * okk[~up].mean():.1f} % ({(~up).sum()})")
        ch = [k for k in changed if k in rows]
        before = sum(ok_against(rows[k], orig[k]) for k in ch)
        after = sum(ok_against(rows[k], fixed[k]) for k in ch)
        print(f"{t}: on the {len(ch)} changed images right against the evaluator's centre {before}, "
              f"against the fixed one {after}")


if __name__ == "__main__":
    main()
