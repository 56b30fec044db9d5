#!/usr/bin/env python3
"""How weight files of the learned evidence take the generated fields of notebook 05_real_images.

    python3 tests/bench/generated_fields.py [FILE[,FILE2...] ...]

Runs the notebook's own field generator (`synthetic`, 40 seeds: green squares on brown soil, rows through one
vanishing point) and its scoring (`centre_ok`, success@(5°, 20 px)), both taken from the notebook's code so the
two cannot drift apart, and prints per net (or comma-joined list of nets, averaged as `--rownet` does) how many
of the 40 centre rows the learned evidence alone and the default find, and on how many the default kept ExG's
detection. No argument: the embedded net. Needs the rowpilot wheel (crates/rowpilot-py) and numpy.
"""
import json, os, sys

import numpy as np  # noqa: F401  (the notebook's code uses it)
from rowpilot import vision

NB = os.path.join(os.path.dirname(__file__), "../../crates/rowpilot-py/notebooks/05_real_images.ipynb")


def notebook_generator():
    cells = ["".join(c["source"]) for c in json.load(open(NB))["cells"] if c["cell_type"] == "code"]
    cell = next(s for s in cells if "def synthetic(" in s)
    scope = {"np": np}
    exec(cell[: cell.index("gt_dir = None")], scope)
    return scope["synthetic"], scope["centre_ok"]


def main():
    synthetic, centre_ok = notebook_generator()
    for arg in sys.argv[1:] or [""]:
        kw = {"rownet": arg.split(",")} if arg else {}
        learned = default = kept = 0
        for seed in range(40):
            img, centre = synthetic(seed)
            d = vision.detect(img, method="ours", config={"evidence": "learned"}, **kw)
            learned += centre_ok(d["center"], centre, img.shape[0])
            d = vision.detect(img, method="ours", **kw)
            default += centre_ok(d["center"], centre, img.shape[0])
            kept += d["evidence"] == "exg"
        print(f"{arg or 'embedded'}: learned {learned} of 40, default {default} of 40 (kept ExG on {kept})")


if __name__ == "__main__":
    main()
