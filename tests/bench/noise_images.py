#!/usr/bin/env python3
"""Whether `rowpilot detect` says "no rows" on pure noise (session 40, `[vp] min_structure`).

Writes 30 noise images into a temporary directory (never the repository): uniform static as PNG and as JPEG at
quality 30 and 75, bluish soil with Gaussian noise as JPEG 75, green with noise at 640 x 480, a night frame
(mean 10, sigma 8); five of each, seeded. Runs `rowpilot detect` on them with the defaults and with the test
off (`min_structure = 0`) and prints, for each kind, how many images got rows and the largest `structure`
[grey, ExG] measured.

    cargo build --release && python3 tests/bench/noise_images.py [--release-bin target/release/rowpilot]

Needs numpy and opencv-python-headless (measurement tooling only).
"""
import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent


def images(rng):
    for i in range(5):
        u = rng.integers(0, 256, (512, 512, 3)).astype(np.uint8)
        yield "uniform png", f"uniform{i}.png", u, []
        yield "uniform jpeg q30", f"uniform_q30_{i}.jpg", u, [cv2.IMWRITE_JPEG_QUALITY, 30]
        yield "uniform jpeg q75", f"uniform_q75_{i}.jpg", u, [cv2.IMWRITE_JPEG_QUALITY, 75]
        soil = np.clip(np.array([60, 90, 120]) + 30 * rng.standard_normal((512, 512, 3)), 0, 255)
        yield "soil jpeg q75", f"soil{i}.jpg", soil.astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 75]
        green = np.clip(np.array([60, 140, 70]) + 40 * rng.standard_normal((480, 640, 3)), 0, 255)
        yield "green 640x480", f"green640_{i}.png", green.astype(np.uint8), []
        night = np.clip(10 + 8 * rng.standard_normal((512, 512, 3)), 0, 255)
        yield "night", f"night{i}.png", night.astype(np.uint8), []


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--release-bin", default=str(HERE / "../../target/release/rowpilot"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "img").mkdir()
        kinds = {}
        for kind, name, im, params in images(np.random.default_rng(5)):
            cv2.imwrite(str(tmp / "img" / name), im, params)
            kinds.setdefault(kind, []).append(Path(name).stem)
        (tmp / "off.toml").write_text("min_structure = 0\n")
        print(f"{'kind':18s} {'rows, test off':>15s} {'rows, default':>14s}  largest structure [grey, ExG]")
        out = {}
        for run, config in [("off", ["--config", str(tmp / "off.toml")]), ("on", [])]:
            out[run] = tmp / run
            subprocess.run([args.release_bin, "detect", str(tmp / "img"), "--out", str(out[run]), *config],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        total = {"off": 0, "on": 0}
        for kind, stems in kinds.items():
            got = {}
            for run in out:
                dets = [json.loads((out[run] / f"{s}.json").read_text()) for s in stems]
                got[run] = sum(1 for d in dets if d["rows"])
                total[run] += got[run]
                if run == "on":
                    st = [d["structure"] for d in dets if d.get("structure")]
                    big = [max(s[0] for s in st), max(s[1] for s in st)] if st else None
            print(f"{kind:18s} {got['off']:>9d} of {len(stems)} {got['on']:>8d} of {len(stems)}  "
                  f"{'-' if big is None else f'[{big[0]:.3f}, {big[1]:.3f}]'}")
        n = sum(len(s) for s in kinds.values())
        print(f"{'all':18s} {total['off']:>9d} of {n} {total['on']:>8d} of {n}")


if __name__ == "__main__":
    main()
