#!/usr/bin/env python3
"""Sim versus real in one metric: the CRDLD evaluator on rendered frames of every preset and on the real images.

    cargo build --release -p rowpilot
    target/release/rowpilot experiment sim-vs-real --out runs/exp
    python3 tests/bench/sim_vs_real.py runs/exp/sim-vs-real \\
        [--crdld ../shared/data/crdld-train] [--eval ../shared/bench/crdld_eval.py]

For each preset folder (images/, label/ drawn from ground truth in CRDLD's format, pred/ from our detector)
it runs the CRDLD evaluator, and, when the real images are there, `rowpilot detect` on them plus the same
evaluator; then prints success@(5°,20px), median and 90th-percentile errors side by side. Needs numpy and
opencv-python-headless (the evaluator's own dependencies).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def evaluate(evaluator, labels, pred):
    with tempfile.TemporaryDirectory() as t:
        js = os.path.join(t, "s.json")
        subprocess.run([sys.executable, evaluator, "--labels", labels, "--pred", pred, "--split", "none",
                        "--json", js], check=True, capture_output=True)
        with open(js) as f:
            overall = json.load(f)["overall"]
    return overall, overall["n_images"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", help="the sim-vs-real experiment folder")
    ap.add_argument("--crdld", default=os.path.join(ROOT, "..", "shared", "data", "crdld-train"))
    ap.add_argument("--eval", default=os.path.join(ROOT, "..", "shared", "bench", "crdld_eval.py"))
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "rowpilot"))
    a = ap.parse_args()
    if not os.path.exists(a.eval):
        sys.exit(f"{a.eval}: the CRDLD evaluator is needed")
    table = []
    for preset in sorted(os.listdir(a.dir)):
        d = os.path.join(a.dir, preset)
        if not os.path.isdir(os.path.join(d, "label")):
            continue
        overall, n = evaluate(a.eval, os.path.join(d, "label"), os.path.join(d, "pred"))
        table.append((f"sim: {preset}", n, overall))
    if os.path.isdir(os.path.join(a.crdld, "label")):
        with tempfile.TemporaryDirectory() as pred:
            subprocess.run([a.bin, "detect", os.path.join(a.crdld, "image"), "--out", pred], check=True,
                           capture_output=True)
            overall, n = evaluate(a.eval, os.path.join(a.crdld, "label"), pred)
        table.append(("real: CRDLD train", n, overall))
    else:
        print(f"(no real images at {a.crdld}: only the rendered presets)", file=sys.stderr)
    print("| images | n | success@(5°,20px) | median Δθ (°) | p90 Δθ (°) | median Δx bottom (px) | p90 Δx bottom (px) |")
    print("|---|---|---|---|---|---|---|")
    for name, n, o in table:
        print(f"| {name} | {n} | {100 * o['success@5deg&20px']:.1f} % | {o['d_theta_median_deg']:.2f} | "
              f"{o['d_theta_p90_deg']:.2f} | {o['d_bottom_median_px']:.1f} | {o['d_bottom_p90_px']:.1f} |")


if __name__ == "__main__":
    main()
