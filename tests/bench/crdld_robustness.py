#!/usr/bin/env python3
"""How our detector's CRDLD score holds up when the same photos come in another form (a proxy for held-out images).

The detector is also scored on real images this machine does not have. They may be smaller (CRDLD has 256 x 256
and 512 x 512 labels), mirrored fields, darker days or harder JPEG compression. This script makes each variant of
the whole training split in a temporary directory (never in the repository), runs `rowpilot detect` on it with
the default configuration and scores it with the shared evaluator (for the mirrored variant against mirrored
labels; the others against the original labels, since the evaluator rescales by the reported width and height):

    as is          the 750 images
    256x256        downscaled by pixel area (the other CRDLD size)
    384x384        downscaled by pixel area
    1024x1024      upscaled (bilinear): a sharper camera's resolution, the same content
    540x540        upscaled (bilinear) to a size whose grid of 4-px cells (135) is not a multiple of 8: the
                   nets run on 128 x 128 of those cells (session 39: the bottom rows, not the top ones)
    640x480        stretched to a camera's 4:3 frame (non-square pixels: rows change their angles)
    mirrored       left-right flipped images and labels (a bias to one side would show here)
    darker         pixel values x 0.6 (an overcast day)
    warm           red x 1.15, blue x 0.85 (another white balance: low sun, a camera's auto white balance)
    cool           red x 0.85, blue x 1.15
    jpeg q40       re-encoded at JPEG quality 40
    bottom 3/4     the top quarter cut away (512 x 384: a camera pitched further down, no far field and no
                   headland); the detections are moved back into the whole frame before scoring
    sky above      a band of sky a third of the photo's height added on top (512 x 683), the detections
                   moved back into the photo's frame before scoring
    noisy          Gaussian noise of sigma 25 levels on every pixel and channel (a sensor at high gain at
                   dusk; session 40: what `min_structure` must not take for noise)

    python3 tests/bench/crdld_robustness.py [--release-bin target/release/rowpilot] [--variant NAME]... [--config C]

Needs numpy and opencv-python-headless (measurement tooling only) and a release build of `rowpilot`.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE / "../../../shared/data/crdld-train"
EVAL = HERE / "../../../shared/bench/crdld_eval.py"


def variants():
    """(name, image transform, mirror the labels, the fraction of the rows cut off at the top)."""
    yield "as is", None, False, 0
    yield "256x256", lambda im: cv2.resize(im, (256, 256), interpolation=cv2.INTER_AREA), False, 0
    yield "384x384", lambda im: cv2.resize(im, (384, 384), interpolation=cv2.INTER_AREA), False, 0
    yield "1024x1024", lambda im: cv2.resize(im, (1024, 1024), interpolation=cv2.INTER_LINEAR), False, 0
    yield "540x540", lambda im: cv2.resize(im, (540, 540), interpolation=cv2.INTER_LINEAR), False, 0
    yield "640x480", lambda im: cv2.resize(im, (640, 480), interpolation=cv2.INTER_LINEAR), False, 0
    yield "mirrored", lambda im: cv2.flip(im, 1), True, 0
    yield "darker", lambda im: np.clip(im.astype(np.float32) * 0.6, 0, 255).astype(np.uint8), False, 0
    # OpenCV's images are BGR.
    yield "warm", lambda im: np.clip(im.astype(np.float32) * [0.85, 1.0, 1.15] + 0.5, 0, 255).astype(np.uint8), False, 0
    yield "cool", lambda im: np.clip(im.astype(np.float32) * [1.15, 1.0, 0.85] + 0.5, 0, 255).astype(np.uint8), False, 0
    yield "jpeg q40", None, False, 0
    yield "bottom 3/4", lambda im: im[round(0.25 * im.shape[0]):], False, 0.25
    yield "sky above", with_sky, False, -SKY
    yield "noisy", noisy, False, 0


SKY = 1.0 / 3.0


def with_sky(im):
    """The photo below a band of sky a third of its height (blue at the top, whitish at the horizon, a little
    noise): a camera pitched up far enough to see the sky over the field's far end."""
    h, w = im.shape[:2]
    n = round(SKY * h)
    t = np.linspace(0.0, 1.0, n)[:, None, None]
    top, horizon = np.array([235.0, 200.0, 150.0]), np.array([232.0, 228.0, 222.0])  # BGR
    sky = top * (1 - t) + horizon * t + np.random.default_rng(0).normal(0, 3, (n, w, 3))
    return np.vstack([np.clip(sky, 0, 255).astype(np.uint8), im])


def noisy(im):
    """Gaussian noise of sigma 25 levels per pixel and channel, the same for every run (seeded by the image)."""
    rng = np.random.default_rng(int(im[:8, :8].sum()))
    return np.clip(im.astype(np.float32) + rng.normal(0, 25, im.shape), 0, 255).astype(np.uint8)


def uncrop(pred, cut):
    """Moves the detections of images whose top fraction `cut` was cut away back into the whole frame (a
    negative `cut`: rows added on top, −cut of the photo's height)."""
    for p in pred.glob("*.json"):
        d = json.loads(p.read_text())
        height = round(d["height"] / (1.0 - cut))
        top = height - d["height"]

        def move(line):
            return None if line is None else [v + top if i % 2 else v for i, v in enumerate(line)]

        d["rows"] = [move(r) for r in d.get("rows") or []]
        d["center"] = move(d.get("center"))
        d["height"] = height
        p.write_text(json.dumps(d))


def success(per_image):
    rows = list(csv.DictReader(open(per_image)))

    def ok(r):
        return r["detected"] == "True" and r["d_theta"] not in ("", "nan") and \
            float(r["d_theta"]) <= 5 and float(r["d_bottom"]) <= 20

    up = [r for r in rows if r["gt_theta"] not in ("", "nan") and abs(float(r["gt_theta"])) <= 15]
    return (100 * sum(map(ok, rows)) / len(rows), 100 * sum(map(ok, up)) / max(1, len(up)),
            np.mean([float(r["time_ms"]) for r in rows if r["time_ms"] not in ("", "nan")]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--release-bin", default=str(HERE / "../../target/release/rowpilot"))
    ap.add_argument("--variant", action="append", default=[], metavar="NAME",
                    help="run only this variant (repeatable; default: all)")
    ap.add_argument("--config", default=None, help="passed to `rowpilot detect --config`")
    args = ap.parse_args()
    images = sorted((DATA / "image").glob("*.jpg"), key=lambda p: int(p.stem))
    print(f"{'variant':10s} {'success':>8s} {'upright':>8s} {'ms/image':>9s}")
    for name, f, mirror_labels, cut in variants():
        if args.variant and name not in args.variant:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            img_dir, lab_dir, pred = tmp / "image", tmp / "label", tmp / "pred"
            for d in (img_dir, lab_dir, pred):
                d.mkdir()
            if f is None and name == "as is":
                img_dir = DATA / "image"
            else:
                for p in images:
                    im = cv2.imread(str(p))
                    q = 40 if name == "jpeg q40" else 95
                    cv2.imwrite(str(img_dir / p.name), f(im) if f else im, [cv2.IMWRITE_JPEG_QUALITY, q])
            labels = DATA / "label"
            if mirror_labels:
                for p in sorted(labels.glob("*.jpg")):
                    cv2.imwrite(str(lab_dir / p.name), cv2.flip(cv2.imread(str(p)), 1), [cv2.IMWRITE_JPEG_QUALITY, 98])
                labels = lab_dir
            config = ["--config", args.config] if args.config else []
            subprocess.run([args.release_bin, "detect", str(img_dir), "--out", str(pred), *config], check=True,
                           stdout=subprocess.DEVNULL)
            if cut:
                uncrop(pred, cut)
            subprocess.run([sys.executable, str(EVAL), "--labels", str(labels), "--pred", str(pred), "--split", "none",
                            "--per-image", str(pred / "per_image.csv")], check=True, stdout=subprocess.DEVNULL)
            s, u, t = success(pred / "per_image.csv")
            print(f"{name:10s} {s:7.1f}% {u:7.1f}% {t:9.2f}", flush=True)


if __name__ == "__main__":
    main()
