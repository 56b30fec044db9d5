#!/usr/bin/env python3
"""Checks the Rust net (crates/rowpilot-vision/src/rownet.rs) against the PyTorch nets its weights came from.

Loads the embedded weight file (rownet.rs's `MEMBERS`: `rownet_context.bin` since session 27, one net) into the
training script's `RowNet`, runs the Rust ensemble and the PyTorch nets (their logits averaged, as rownet.rs does
for several) on the same decoded pixels (each image is written as a PNG first, so both read identical RGB), and
prints the largest and mean difference of the cell probabilities in levels of 255.

    cargo build --release -p rowpilot-vision --example rownet_dump
    python3 tests/bench/rownet_vs_torch.py [--rownet A.bin,B.bin] IMAGE...

`--rownet` checks other weight files instead (any width rownet.rs reads: 16, 24 or 32 channels; RWN1–RWN5).
`--rectified VX,VY[,SCALE] [--rectified-net FILE]` checks the rectified pass instead (`RowNet::run_rectified`
after the plain run, about that V, zoomed out by SCALE about the image centre, with the embedded
`rownet_rectified.bin` or FILE) against train_rownet.py's `rectify` and the PyTorch net.

Needs numpy, opencv-python-headless and torch.
"""
import os, subprocess, sys, tempfile

import cv2
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(__file__))
from train_rownet import load_net as load, rectify  # noqa: E402  (other bench scripts import load from here)

ROOT = os.path.join(os.path.dirname(__file__), "../..")


MEMBERS = ("rownet_context.bin",)


def main():
    args = sys.argv[1:]
    files = [os.path.join(ROOT, "crates/rowpilot-vision/src", m) for m in MEMBERS]
    env = dict(os.environ)
    if args[:1] == ["--rownet"]:  # --rownet A,B: other weight files (rownet_dump's ROWNET_FILES)
        if len(args) < 2:
            sys.exit("rownet_vs_torch: --rownet needs a comma-separated list of weight files")
        files = args[1].split(",")
        env["ROWNET_FILES"] = ",".join(os.path.abspath(f) for f in files)
        args = args[2:]
    rect = None
    if args[:1] == ["--rectified"]:  # --rectified VX,VY[,SCALE] [--rectified-net FILE]
        try:
            v = [float(t) for t in args[1].split(",")]
            assert len(v) in (2, 3)
        except (IndexError, ValueError, AssertionError):
            sys.exit("rownet_vs_torch: --rectified needs VX,VY[,SCALE]")
        env["ROWNET_RECTIFIED"] = args[1]
        rect_file = os.path.join(ROOT, "crates/rowpilot-vision/src/rownet_rectified.bin")
        args = args[2:]
        if args[:1] == ["--rectified-net"]:
            if len(args) < 2:
                sys.exit("rownet_vs_torch: --rectified-net needs a weight file")
            rect_file = os.path.abspath(args[1])
            env["ROWNET_RECTIFIED_FILE"] = rect_file
            args = args[2:]
        rect = (v[:2], v[2] if len(v) == 3 else 1.0, load(rect_file))
    nets = [load(f) for f in files]
    assert len({(n.normalise, n.fine) for n in nets}) == 1, "the members see different inputs"
    net = nets[0]
    exe = os.path.join(ROOT, "target/release/examples/rownet_dump")
    worst = 0
    means = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in args:
            bgr = cv2.imread(path)
            h, w = bgr.shape[:2]
            cell = max(min(w, h) // 128, 1)
            gw, gh = w // cell, h // cell
            png = os.path.join(tmp, "in.png")
            cv2.imwrite(png, bgr)
            pgm = os.path.join(tmp, "out.pgm")
            subprocess.run([exe, png, pgm, str(cell)], check=True, env=env)
            ours = cv2.imread(pgm, cv2.IMREAD_UNCHANGED).astype(np.int32)
            nw, nh = gw & ~7, gh & ~7
            rgb = bgr[: nh * cell, : nw * cell, ::-1].astype(np.float32)
            if net.fine:  # RWN4: 2 x 2 sub-cells per cell, each the mean of its first cell // 2 px square
                s = cell // 2
                sub = rgb.reshape(nh, cell, nw, cell, 3)[:, : 2 * s, :, : 2 * s]
                cells = sub.reshape(nh, 2, s, nw, 2, s, 3).mean(axis=(2, 5)).reshape(2 * nh, 2 * nw, 3)
                cells = cells / 255.0 - 0.5
            else:
                cells = rgb.reshape(nh, cell, nw, cell, 3).mean(axis=(1, 3)) / 255.0 - 0.5
            x = torch.tensor(cells).permute(2, 0, 1)[None].contiguous()
            if net.normalise:  # each colour over its image mean, minus 1 (train_rownet.py --norm)
                x = (x + 0.5) / (x + 0.5).mean((2, 3), keepdim=True).clamp(min=1e-3) - 1
            with torch.no_grad():
                if rect is not None:  # the plain run's cells, warped as rownet.rs does, into the rectified net
                    (vx, vy), scale, rnet = rect
                    vp = torch.tensor([[vx, vy]], dtype=torch.float64)
                    x, _ = rectify(x, x[:, :1], vp, float(cell), torch.tensor([scale]), (w - 1) / 2)
                    nets = [rnet]
                logits = sum(n(x) for n in nets) / len(nets)
                p = torch.sigmoid(logits)[0, 0].numpy()
            ref = np.rint(p * 255).astype(np.int32)
            d = np.abs(ours[:nh, :nw] - ref)
            worst = max(worst, int(d.max()))
            means.append(float(d.mean()))
            print(f"{path}: max {d.max()} mean {d.mean():.4f} levels", flush=True)
    print(f"all: max {worst}, mean {np.mean(means):.4f} levels of 255 over {len(means)} images")


if __name__ == "__main__":
    main()
