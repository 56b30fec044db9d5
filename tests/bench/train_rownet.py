#!/usr/bin/env python3
"""Trains rowpilot's learned row evidence (`evidence = "learned"`, crates/rowpilot-vision/src/rownet.rs) and
writes its weights, `crates/rowpilot-vision/src/rownet.bin` by default.

The shipped net (since session 27) is `--context --out crates/rowpilot-vision/src/rownet_context.bin` (seed 0,
all images): two more 3 x 3 layers at the coarsest level, dilated 4 and 8, weights file `RWN5`. The nets shipped
before stay in the tree: session 26's `rownet_student.bin`, distilled from sessions 19–25's pair (averaged at run
time: rownet.rs, `Ensemble`), this script's defaults (`rownet.bin`, seed 0) and `--seed 1 --out
crates/rowpilot-vision/src/rownet_seed1.bin`, by `--teacher crates/rowpilot-vision/src/rownet.bin --teacher
crates/rowpilot-vision/src/rownet_seed1.bin --out crates/rowpilot-vision/src/rownet_student.bin`. Any weight file
runs without rebuilding through `rowpilot detect --rownet FILE [--rownet FILE2 ...]`.

The net sees the cell means of the image (4 x 4 px cells of a 512 x 512 CRDLD image, RGB / 255 - 0.5;
weights file `RWN1`) and predicts, per cell, whether a labelled crop-row centre line passes through it (the
label image's lines, area-resized to the cell grid, as soft targets). The shipped weights are trained on **all 750 images** (the
default, `--half all`, since session 15); the recipe is judged only by cross-validation, on images the net
being scored has not seen (crates/rowpilot-vision/JOURNAL.md, "cross-validated"; `crdld_cv.py`):

    python3 tests/bench/train_rownet.py ../shared/data/crdld-train [--epochs 150] [--seed 0] [--out PATH]
        [--half all|even|odd | --leave-out-quarter Q | --leave-out-block B] [--rotate P] [--gain LO HI] [--norm]
        [--zoom Z] [--shear P K] [--color J S] [--shadow P] [--teacher FILE [--teacher FILE2] [--teacher-weight A]]
        [--channels C] [--coords | --fine | --context [--context-layers 2|4]] [--upright-from TABLE]
        [--no-mirror] [--centre-weight K GT_DIR]

`--half even` / `--half odd` train on one half (two-fold cross-validation; the first shipped net, session 13,
was `--half even`); `--leave-out-quarter Q` trains on the three quarters i % 4 != Q (four-fold, 562 images per
net, the closest to the shipped net that can still be scored on unseen images). Neighbouring indices often
come from the same field (65 % of the images' nearest neighbours in colour are within 5 indices:
`crdld_neighbours.py`), so the interleaved folds share fields between training and scoring; `--leave-out-block
B` leaves out the B-th of four contiguous blocks of indices instead (blocked cross-validation: mostly fields
the net has not seen).

`--rotate P`, `--gain LO HI`, `--norm`, `--zoom Z` and `--shear P K` were tried against the blocked folds and
not shipped (crates/rowpilot-vision/JOURNAL.md, sessions 17–20): rotating a share P of the crops by up to ±45° (zoomed in, no empty
corners) traded upright crops for rotated ones; a wider brightness range (0.55–1.3 against the default
0.85–1.15) did not gain; each colour over its image mean (`--norm`, writes `RWN2`, which rownet.rs also reads)
gained rotated crops and lost upright ones and shadows; zooming each crop in by up to Z = 1.3 (session 18)
lost on three of the four blocks, and so did `--epochs 60` (all four) and `--epochs 300` (three); shearing
half the crops sideways (`--shear 0.5 0.12`, session 20, so the centre row leans as with a camera off the row)
gained rotated crops and lost upright ones, like `--rotate`; but a second seed of the shipped recipe moves the
score as far (2 points overall, up to 7 on a block), so none of these is a clear loss or gain either.
Session 22: `--coords` (each position's x and y as two more input channels, weights file RWN3) and `--fine`
(2 x 2 px sub-cells, 48 input channels, RWN4) lost upright crops on the blocked folds (crates/rowpilot-vision/JOURNAL.md).
Session 24: `--upright-from TABLE` (train on the upright images of an evaluator's per-image table only) lost
upright crops on the blocked folds too (crates/rowpilot-vision/JOURNAL.md). Session 25: `--color J S` (per-channel gains and a
saturation factor per crop) scored as the default recipe on the blocked folds, and `--teacher FILE ...`
(distillation: the targets mixed with the mean probability of given nets, here the two seeds trained without
the same block) gave one net as good as the two averaged on the blocked folds, at half their time, but 2
points worse on its own training images (shipped in session 26, after the interleaved folds; crates/rowpilot-vision/JOURNAL.md).
Session 27: `--context` (two more layers at 16 x 16, dilated 4 and 8, RWN5) beat the plain recipe and the
student on both kinds of folds and ships (crates/rowpilot-vision/JOURNAL.md). Session 28, against it on the blocked folds (crates/rowpilot-vision/JOURNAL.md):
`--context-layers 4` (four layers there, dilated 4, 8, 4, 8, RWN6), `--no-mirror` (no left-right mirroring)
and `--centre-weight` (the scored centre row's cells weigh more) did not gain. Session 31: `--shadow P` (cast
shadows on a share P of the crops, `cast_shadow`) did not gain either, not even on the shadowed images.
Session 34: `--color 0.1 0.3` (session 25's colour jitter) with `--context`, for both nets, against photos
in another white balance (red x 1.15 and blue x 0.85, or the reverse): the shipped nets lost 5.9 and 3.9
points there on the blocked folds, the jittered ones 1.6 and 1.9, and they score as well on the photos as
they are (crates/rowpilot-vision/JOURNAL.md); both embedded nets are trained so since. The defaults draw the same random numbers as
before these options existed.

Needs numpy, opencv-python-headless and torch (CPU). Deterministic for a given torch build, thread count (two)
and `--seed` (0 by default; another seed shows how far a score moves between trainings of one recipe). The
architecture must match rownet.rs: a small U-Net-like net at 64 x 64 / 32 x 32 / 16 x 16 (16 channels, or
`--channels 24` / `32`, which rownet.rs also runs: tried in session 21, not shipped, crates/rowpilot-vision/JOURNAL.md),
pixel-unshuffled input, pixel-shuffled output.
"""
import argparse, json, math, os, time

import cv2
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

C = 16


class DwPw(nn.Module):
    """Depthwise 3 x 3, ReLU, pointwise 1 x 1 (the two layers at 64 x 64, where a full 3 x 3 costs most)."""

    def __init__(self, c):
        super().__init__()
        self.dw = nn.Conv2d(c, c, 3, padding=1, groups=c)
        self.pw = nn.Conv2d(c, c, 1)

    def forward(self, x):
        return self.pw(F.relu(self.dw(x)))


def coord_planes(n, h, w):
    """The two position channels of an `RWN3` net at its input level (64 x 64 for a 512 image): x and y of
    each position's centre, -1 at the left / top edge to +1 at the right / bottom one (rownet.rs adds their
    share of the first layer to its output)."""
    tx = (torch.arange(w, dtype=torch.float32) + 0.5) * 2 / w - 1
    ty = (torch.arange(h, dtype=torch.float32) + 0.5) * 2 / h - 1
    return torch.stack([tx[None, :].expand(h, w), ty[:, None].expand(h, w)])[None].expand(n, 2, h, w)


class RowNet(nn.Module):
    def __init__(self, c=C, coords=False, fine=False, context=0):
        super().__init__()
        # context: the number of layers at W/8 after c6 (0; 2: RWN5; 4: RWN6), dilated 4, 8, 4, 8.
        self.coords, self.fine, self.context = coords, fine, context
        # fine (RWN4): the input is 2 x 2 sub-cells per cell (256 x 256 for a 512 image), unshuffled by 4.
        self.p1 = nn.Conv2d((48 if fine else 12) + 2 * coords, c, 1)
        self.c2 = DwPw(c)
        self.c3 = nn.Conv2d(c, c, 3, padding=1)
        self.c4 = nn.Conv2d(c, c, 3, padding=2, dilation=2)
        self.c5 = nn.Conv2d(c, c, 3, padding=1)
        self.c6 = nn.Conv2d(c, c, 3, padding=2, dilation=2)
        # RWN5: two more layers at W/8, dilated 4 and 8 (a 16 x 16 grid's rows seen whole); RWN6: four.
        self.ctx = nn.ModuleList(nn.Conv2d(c, c, 3, padding=d, dilation=d) for d in (4, 8, 4, 8)[:context])
        self.c7 = nn.Conv2d(c, c, 3, padding=1)
        self.c8 = DwPw(c)
        self.out = nn.Conv2d(c, 4, 1)

    def forward(self, x):
        x = F.pixel_unshuffle(x, 4 if self.fine else 2)
        if self.coords:
            x = torch.cat([x, coord_planes(len(x), x.shape[2], x.shape[3])], 1)
        a = F.relu(self.c2(F.relu(self.p1(x))))
        b = F.avg_pool2d(a, 2)
        b = F.relu(self.c4(F.relu(self.c3(b))))
        c = F.avg_pool2d(b, 2)
        c = F.relu(self.c6(F.relu(self.c5(c))))
        for layer in self.ctx:
            c = F.relu(layer(c))
        b = F.relu(self.c7(F.interpolate(c, scale_factor=2, mode="nearest") + b))
        a = F.relu(self.c8(F.interpolate(b, scale_factor=2, mode="nearest") + a))
        return F.pixel_shuffle(self.out(a), 2)


def tensors(net):
    """The weights in rownet.rs's order."""
    m = net
    order = [m.p1, m.c2.dw, m.c2.pw, m.c3, m.c4, m.c5, m.c6] + list(m.ctx)
    order += [m.c7, m.c8.dw, m.c8.pw, m.out]
    for layer in order:
        yield layer.weight.detach().numpy()
        yield layer.bias.detach().numpy()


def write_net(path, tag, net):
    """Writes `net` as a weight file rownet.rs reads: the 4-byte `tag`, then `tensors(net)` as little-endian f32."""
    with open(path, "wb") as f:
        f.write(tag)
        for t in tensors(net):
            f.write(np.ascontiguousarray(t, dtype="<f4").tobytes())


def warp(t, m, **kw):
    """`t` resampled through the affine maps `m` (output to input, normalised coordinates) on its own grid, so
    the images and their targets may differ in size (`--fine`: 256 x 256 against 128 x 128; bilinear)."""
    return F.grid_sample(t, F.affine_grid(m, list(t.shape), align_corners=False), align_corners=False, **kw)


def rotate(x, y, share):
    """Rotates `share` of the batch by a uniform angle in [-45, 45] deg about the centre, zoomed in by
    |cos| + |sin| so the rotated crop has no empty corner; image and target alike (bilinear)."""
    n = len(x)
    th = (torch.rand(n) * 2 - 1) * np.pi / 4 * (torch.rand(n) < share)
    c, s = torch.cos(th), torch.sin(th)
    z = 1 / (c.abs() + s.abs())
    m = torch.stack([torch.stack([c * z, -s * z, torch.zeros(n)], 1), torch.stack([s * z, c * z, torch.zeros(n)], 1)], 1)
    return warp(x, m), warp(y, m)


def shear(x, y, share, kmax):
    """Shears `share` of the batch sideways about the top row, x' = x + k·(y − y_top), k uniform in [−kmax, kmax]
    (kmax 0.12: the bottom row moves up to ±61 px of 512): what moving the camera sideways over flat ground does
    to the image (a ground point moves by f·d/Z, and 1/Z grows linearly from the horizon down), so the centre
    row leans like the rows of a robot off the row's centre line. The vanishing point near the top stays put.
    Image and target alike (bilinear, the borders mirrored)."""
    n = len(x)
    k = (torch.rand(n) * 2 - 1) * kmax * (torch.rand(n) < share)
    one, zero = torch.ones(n), torch.zeros(n)
    # affine_grid maps output to input coordinates (normalised to [-1, 1]): x_in = x_out - k (y_out + 1).
    m = torch.stack([torch.stack([one, -k, -k], 1), torch.stack([zero, one, zero], 1)], 1)
    return warp(x, m, padding_mode="reflection"), warp(y, m, padding_mode="reflection")


def zoom(x, y, zmax):
    """Zooms each crop in by a uniform factor in [1, zmax] about a uniform point that keeps the window inside
    the crop (no empty border); image and target alike (bilinear)."""
    n = len(x)
    s = 1 / (1 + (zmax - 1) * torch.rand(n))
    tx, ty = (torch.rand(n) * 2 - 1) * (1 - s), (torch.rand(n) * 2 - 1) * (1 - s)
    zero = torch.zeros(n)
    m = torch.stack([torch.stack([s, zero, tx], 1), torch.stack([zero, s, ty], 1)], 1)
    return warp(x + 0.5, m) - 0.5, warp(y, m)


def load_net(path):
    """A RowNet with the weights of any file rownet.rs reads (`RWN1`–`RWN6`; 16, 24 or 32 channels, from its
    size), as `tensors` wrote them; `net.normalise` is set for `RWN2` (its input: each colour over its image
    mean, minus 1). `rownet_vs_torch.py` and the other bench scripts load nets through this."""
    data = open(path, "rb").read()
    tag = data[:4]
    if tag not in (b"RWN1", b"RWN2", b"RWN3", b"RWN4", b"RWN5", b"RWN6"):
        raise SystemExit(f"{path}: not a RWN1, RWN2, RWN3, RWN4, RWN5 or RWN6 weights file")
    coords = tag == b"RWN3"  # two position channels more at the input: 2·C weights more
    fine = tag == b"RWN4"  # 48 input channels of 2 x 2 px sub-cells: 36·C weights more
    context = {b"RWN5": 2, b"RWN6": 4}.get(tag, 0)  # 3 x 3 layers at the coarsest level: 9·C² + C each
    # 47·C² + 44·C + 4 floats for C hidden channels, + 2·C or 36·C, + the context layers
    linear = 46 if coords else 80 if fine else 44
    floats = (len(data) - 4) // 4
    widths = [c for c in (16, 24, 32) if (47 + 9 * context) * c * c + (linear + context) * c + 4 == floats]
    if not widths or len(data) % 4:
        raise SystemExit(f"{path}: {len(data) - 4} bytes after the tag fit no RowNet of 16, 24 or 32 channels")
    net = RowNet(widths[0], coords, fine, context)
    net.normalise = tag == b"RWN2"
    vals = np.frombuffer(data, dtype="<f4", offset=4)
    k = 0
    for t in tensors(net):  # detached numpy views of the parameters, in the file's order: written through
        t[...] = vals[k : k + t.size].reshape(t.shape)
        k += t.size
    return net.eval()


def centre_weights(k, gt_json):
    """`--centre-weight`: the 128 x 128 loss weights of one image, 1 + k exp(-d^2 / (2 (12 px)^2)) with d the
    distance across (in px of the 512 x 512 image) from its centre row in the evaluator's ground truth (`center`
    of `crdld_eval.py --dump-gt`), 1 everywhere without one."""
    wm = np.ones((128, 128), np.float32)
    try:
        g = json.load(open(gt_json))["center"]
    except (OSError, ValueError, KeyError) as e:
        raise SystemExit(f"{gt_json}: {e}")
    if g is not None and abs(g[3] - g[1]) > 1e-6:
        x1, y1, x2, y2 = g
        c = (np.arange(128) + 0.5) * 4 - 0.5  # cell centres, px of a 512 image
        d = c[None, :] - (x1 + (x2 - x1) * (c - y1) / (y2 - y1))[:, None]
        wm += k * np.exp(-d * d / (2 * 12.0**2))
    return wm


def label_vp(rows):
    """The labelled rows' vanishing point (px): the least-squares intersection of the lines `rows` ([x1, y1, x2,
    y2] each, the evaluator's ground truth), in homogeneous coordinates so that parallel rows work; a point at
    infinity (or fewer than two rows) is pushed to 1e5 px away in its direction (straight up without rows), where
    the rectifying warp is the identity within a fraction of a pixel."""
    if rows is None or len(rows) < 2:
        return (256.0, -1e5)
    lines = []
    for x1, y1, x2, y2 in rows:
        l = np.cross([x1, y1, 1.0], [x2, y2, 1.0])
        lines.append(l / max(np.hypot(l[0], l[1]), 1e-12))
    v = np.linalg.svd(np.array(lines))[2][-1]
    if abs(v[2]) < 1e-5 * np.hypot(v[0], v[1]):
        d = v[:2] / np.hypot(v[0], v[1])
        d = -d if d[1] > 0 else d
        return (256 + 1e5 * d[0], 256 + 1e5 * d[1])
    return (v[0] / v[2], v[1] / v[2])


def bottom_spacing(rows, min_len):
    """The median gap (px) between the bottom-row (y = 511) crossings of `rows` ([x1, y1, x2, y2] each) at least
    `min_len` px tall, the upper one of an even count as vp.rs's `median_gap`; 512 / 6 with fewer than two (vp.rs's
    fallback)."""
    xs = sorted(x1 + (x2 - x1) * (511.0 - y1) / (y2 - y1) for x1, y1, x2, y2 in rows
                if abs(y2 - y1) >= max(min_len, 1e-9))
    return float(np.sort(np.diff(xs))[(len(xs) - 1) // 2]) if len(xs) >= 2 else 512.0 / 6.0


RECTIFIED_MAX_T = 8.0  # rownet.rs: rows magnified more than this (near V) are mid-grey


def rectify(x, y, vp, cell=4.0, scale=None, centre=None):
    """rownet.rs's `RowNet::run_rectified` on a batch: the cell grids `x` (N, 3, H, W; RGB / 255 - 0.5) and
    targets `y` (N, 1, H, W) warped about the vanishing points `vp` (N, 2; px of the image, whose bottom row is
    H * cell - 1) so that every line through V is vertical. Cell row j keeps its y (centre (j + 0.5) cell - 0.5);
    the cell at x' samples its row at x = Vx + (x' - Vx) / t, t = (bottom - Vy) / (y - Vy), linearly between the
    two nearest cell centres (clamped to the grid within half a cell of it); rows above V or with t >
    RECTIFIED_MAX_T and samples further outside are 0 (mid-grey; no row). With `scale` (N,; rownet.rs's
    `scale`, `--rectified-scale`), the frame is also zoomed out about `centre` C (px; default the grid's
    centre, W cell / 2 - 0.5): the cell at x' samples the line through V that crosses the bottom row at
    C + scale (x' - C)."""
    n, _, h, w = x.shape
    bottom = h * cell - 1.0
    xc = (torch.arange(w, dtype=torch.float64) + 0.5) * cell - 0.5
    yc = (torch.arange(h, dtype=torch.float64) + 0.5) * cell - 0.5
    vx, vy = vp[:, 0:1, None], vp[:, 1:2, None]
    den = yc[None, :, None] - vy
    t = (bottom - vy) / den
    row_ok = (den > 0) & (t <= RECTIFIED_MAX_T)
    xb = xc[None, None, :]
    if scale is not None:
        c = w * cell / 2 - 0.5 if centre is None else centre
        xb = c + scale.to(torch.float64)[:, None, None] * (xb - c)
    u = (vx + (xb - vx) / torch.where(row_ok, t, torch.ones_like(t)) + 0.5) / cell - 0.5
    ok = row_ok & (u >= -0.5) & (u <= w - 0.5)
    gx = (2 * u.clamp(0, w - 1) + 1) / w - 1
    gy = ((2 * torch.arange(h, dtype=torch.float64) + 1) / h - 1)[None, :, None].expand_as(gx)
    grid = torch.stack([gx, gy], -1).float()
    m = ok.float()[:, None]
    sample = lambda t_: F.grid_sample(t_, grid, align_corners=False, padding_mode="border") * m
    return sample(x), sample(y)


def color_jitter(x, j, s):
    """Each crop's R, G, B times gains uniform in [1 - j, 1 + j] (one per channel), then its saturation times a
    factor uniform in [1 - s, 1 + s] (each pixel moved from or towards its grey, the mean of its channels):
    a redder or yellower soil, a bluer sky light, paler or darker leaves. The input stays RGB / 255 - 0.5."""
    n = len(x)
    v = (x + 0.5) * (1 + j * (2 * torch.rand(n, 3, 1, 1) - 1))
    grey = v.mean(1, keepdim=True)
    v = grey + (v - grey) * (1 + s * (2 * torch.rand(n, 1, 1, 1) - 1))
    return v.clamp(0, 1) - 0.5


def cast_shadow(x, share):
    """Cast shadows on a share of the crops (the robot's, a person's, a hedge's: CRDLD's front and horizontal
    shadows): the cells on one side of a random straight edge (or inside a band between two parallel edges,
    half the time) are darkened to a factor uniform in [0.3, 0.7] of their light, the blue a little less (shade
    is lit by the blue sky: blue's factor times [1, 1.25], at most 1), with an edge 1-4 cells soft. The input
    stays RGB / 255 - 0.5; the targets do not change (a shadow moves no row)."""
    n, _, h, w = x.shape
    pick = torch.rand(n) < share
    k = int(pick.sum())
    if k == 0:
        return x
    yy, xx = torch.meshgrid(torch.arange(h, dtype=x.dtype), torch.arange(w, dtype=x.dtype), indexing="ij")
    th = 2 * math.pi * torch.rand(k, 1, 1)
    # Signed distance (cells) of each cell to an edge through a random point of the crop.
    px, py = w * torch.rand(k, 1, 1), h * torch.rand(k, 1, 1)
    d = (xx - px) * torch.cos(th) + (yy - py) * torch.sin(th)
    soft = 1 + 3 * torch.rand(k, 1, 1)
    m = torch.sigmoid(d / soft)
    band = torch.rand(k, 1, 1) < 0.5
    width = (0.1 + 0.4 * torch.rand(k, 1, 1)) * h
    m = torch.where(band, m * torch.sigmoid((width - d) / soft), m)
    f = 0.3 + 0.4 * torch.rand(k, 1, 1, 1)
    fc = f.repeat(1, 3, 1, 1)
    fc[:, 2] = (f[:, 0] * (1 + 0.25 * torch.rand(k, 1, 1))).clamp(max=1.0)
    mult = 1 - m[:, None] * (1 - fc)
    x = x.clone()
    x[pick] = (x[pick] + 0.5) * mult - 0.5
    return x


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("data", help="crdld-train directory (image/, label/)")
    ap.add_argument("--epochs", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0,
                    help="torch and numpy seed (0: the shipped net); another seed measures how much a score moves "
                         "between trainings of one recipe")
    ap.add_argument("--half", choices=("all", "even", "odd"), default="all", help="the images to train on")
    ap.add_argument("--leave-out-quarter", type=int, choices=(0, 1, 2, 3), default=None, metavar="Q",
                    help="train on the three quarters i %% 4 != Q instead of --half (four-fold cross-validation)")
    ap.add_argument("--leave-out-block", type=int, choices=(0, 1, 2, 3), default=None, metavar="B",
                    help="train without the B-th of four contiguous blocks of indices (blocked cross-validation)")
    ap.add_argument("--rotate", type=float, default=0.0, metavar="P",
                    help="rotate this share of the training crops by up to +-45 deg, zoomed in so no corner is empty "
                         "(how CRDLD's own rotated crops are made)")
    ap.add_argument("--gain", type=float, nargs=2, default=(0.85, 1.15), metavar=("LO", "HI"),
                    help="brightness gain range, drawn uniformly (brighter and darker days; with the "
                         "--norm input a gain cancels)")
    ap.add_argument("--zoom", type=float, default=1.0, metavar="Z",
                    help="zoom every training crop in by a uniform factor in [1, Z] about a random point inside it "
                         "(nearer or lower cameras, wider rows; tried in session 18, not shipped)")
    ap.add_argument("--shear", type=float, nargs=2, default=(0.0, 0.12), metavar=("P", "K"),
                    help="shear this share P of the training crops sideways about the top row by up to K "
                         "(x' = x + k y; 0.12 moves the bottom row by up to 61 px): a camera moved sideways, so "
                         "the centre row leans (tried in session 20, not shipped)")
    ap.add_argument("--color", type=float, nargs=2, default=(0.0, 0.0), metavar=("J", "S"),
                    help="colour jitter per crop: each of R, G, B times its own gain in [1 - J, 1 + J], and the "
                         "saturation (the distance of each pixel's colour from its grey) times one in [1 - S, 1 + S]: "
                         "other soils, light and leaf colours (session 25)")
    ap.add_argument("--shadow", type=float, default=0.0, metavar="P",
                    help="cast a shadow on this share of the training crops (cast_shadow; session 31); 0: none")
    ap.add_argument("--teacher", action="append", default=[], metavar="FILE",
                    help="distil: the targets become (1 - A) label + A sigmoid(mean logit of these nets) on the "
                         "training images, computed once (repeat for an ensemble; RWN1, RWN3, RWN5 or RWN6 files)")
    ap.add_argument("--teacher-weight", type=float, default=0.5, metavar="A",
                    help="the teachers' share A of the targets (with --teacher)")
    ap.add_argument("--channels", type=int, default=C, metavar="C",
                    help="channels of every hidden layer (16, shipped; rownet.rs reads 16, 24 or 32 from the file's size)")
    ap.add_argument("--norm", action="store_true",
                    help="the net sees each colour over its image mean, minus 1 (weights file RWN2; tried in "
                         "session 17, not shipped) instead of RGB / 255 - 0.5 (RWN1)")
    ap.add_argument("--coords", action="store_true",
                    help="two more input channels, each position's x and y in the image (weights file RWN3): "
                         "where rows usually are, for rows whose plants are hard to see")
    ap.add_argument("--context", action="store_true",
                    help="two more 3 x 3 layers at the coarsest level, dilated 4 and 8 (weights file RWN5)")
    ap.add_argument("--context-layers", type=int, choices=(2, 4), default=2, metavar="N",
                    help="with --context: 2 (RWN5) or 4 layers, dilated 4, 8, 4, 8 (weights file RWN6)")
    ap.add_argument("--fine", action="store_true",
                    help="the net sees the means of 2 x 2 px sub-cells (256 x 256 of a 512 image) instead of "
                         "4 x 4 px cells, unshuffled by 4 into 48 channels (weights file RWN4)")
    ap.add_argument("--no-mirror", action="store_true",
                    help="do not mirror half the crops left to right (CRDLD's upright rows lean mostly one way: "
                         "76-82 %% of them by more than +1 deg in every block; tried in session 28, not shipped)")
    ap.add_argument("--centre-weight", nargs=2, default=None, metavar=("K", "GT_DIR"),
                    help="weigh each cell's loss by 1 + K exp(-d^2 / (2 (12 px)^2)), d its distance across from the "
                         "image's centre row in GT_DIR/<i>.json (crdld_eval.py --dump-gt): the row that is scored "
                         "(tried in session 28)")
    ap.add_argument("--rectified", nargs=2, default=None, metavar=("GT_DIR", "DET_DIR"),
                    help="train the net of the rectified pass (rownet.rs run_rectified, [vp] rectified): each "
                         "image's cells warped about a vanishing point so that its rows are vertical, the labelled "
                         "rows' (GT_DIR/<i>.json, crdld_eval.py --dump-gt) or, half the time, a detection's "
                         "(DET_DIR/<i>.json of rowpilot detect, its vanishing_point: V as the detector finds it, "
                         "errors included; session 29 used the blocked folds' detections); with --context")
    ap.add_argument("--rectified-scale", type=float, nargs=2, default=None, metavar=("S", "MAX"),
                    help="with --rectified: zoom the rectified frame out about the image centre by the row "
                         "spacing at the bottom row over S px (of a 512 px wide image), clamped to [1, MAX] "
                         "(rownet.rs `scale`, [vp] rectified_spacing / rectified_max_scale): the labelled rows' "
                         "median gap, or the detection's with its V; times a factor uniform in [0.9, 1.1]")
    ap.add_argument("--upright-from", default=None, metavar="CSV",
                    help="train only on the upright images (|gt_theta| <= 15 deg, as crdld_halves.py) of this "
                         "crdld_eval.py --per-image table; the rotated crops are left out of training")
    ap.add_argument("--threads", type=int, default=2,
                    help="torch's CPU threads (1 to train two nets side by side on two cores)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__),
                                                  "../../crates/rowpilot-vision/src/rownet.bin"))
    a = ap.parse_args()
    if a.leave_out_quarter is not None and a.leave_out_block is not None:
        ap.error("--leave-out-quarter and --leave-out-block exclude each other")
    if not (0.0 <= a.shear[0] <= 1.0 and a.shear[1] >= 0.0):
        ap.error(f"--shear {a.shear[0]} {a.shear[1]}: the share P must lie in [0, 1] and K must not be negative")
    if a.rectified is not None and (not a.context or a.rotate or a.zoom > 1 or a.shear[0] or a.teacher or a.centre_weight):
        ap.error("--rectified: with --context, and without --rotate, --zoom, --shear, --teacher, --centre-weight")
    if a.rectified_scale is not None and (a.rectified is None or not (a.rectified_scale[0] > 0 and a.rectified_scale[1] >= 1)):
        ap.error("--rectified-scale S MAX: with --rectified, S > 0 and MAX >= 1")
    if a.coords + a.norm + a.fine + a.context > 1:
        ap.error("--coords, --norm, --fine and --context exclude each other (no weights file format holds two)")
    if a.channels not in (16, 24, 32):
        ap.error(f"--channels {a.channels}: rownet.rs runs 16, 24 or 32")
    if not (0.0 <= a.color[0] < 1.0 and 0.0 <= a.color[1] <= 1.0):
        ap.error(f"--color {a.color[0]} {a.color[1]}: J must lie in [0, 1) and S in [0, 1]")
    if not 0.0 <= a.shadow <= 1.0:
        ap.error(f"--shadow {a.shadow}: the share must lie in [0, 1]")
    if not a.zoom >= 1.0:
        ap.error(f"--zoom {a.zoom}: the largest zoom factor must be at least 1 (1: no zoom)")
    torch.manual_seed(a.seed)
    np.random.seed(a.seed)
    torch.set_num_threads(a.threads)
    xs, ys, ws, vps, sps = [], [], [], [], []
    n = len([f for f in os.listdir(os.path.join(a.data, "image")) if f.endswith(".jpg")])
    if a.leave_out_quarter is not None:
        train = [i for i in range(n) if i % 4 != a.leave_out_quarter]
    elif a.leave_out_block is not None:
        train = [i for i in range(n) if i * 4 // n != a.leave_out_block]
    else:
        first, step = {"even": (0, 2), "odd": (1, 2), "all": (0, 1)}[a.half]
        train = range(first, n, step)
    if a.upright_from is not None:
        import csv
        upright = set()
        with open(a.upright_from) as f:
            for r in csv.DictReader(f):
                if abs(float(r["gt_theta"])) <= 15:
                    upright.add(int(r["image"].rsplit(".", 1)[0]))
        train = [i for i in train if i in upright]
    for i in train:
        im = cv2.imread(os.path.join(a.data, "image", f"{i}.jpg"))[:, :, ::-1]
        lab = cv2.imread(os.path.join(a.data, "label", f"{i}.jpg"), 0)
        side = 256 if a.fine else 128
        xs.append(cv2.resize(im, (side, side), interpolation=cv2.INTER_AREA))
        ys.append(cv2.resize((lab > 128).astype(np.float32), (128, 128), interpolation=cv2.INTER_AREA))
        if a.centre_weight is not None:
            ws.append(centre_weights(float(a.centre_weight[0]), os.path.join(a.centre_weight[1], f"{i}.json")))
        if a.rectified is not None:
            try:
                lab = json.load(open(os.path.join(a.rectified[0], f"{i}.json")))
                det = json.load(open(os.path.join(a.rectified[1], f"{i}.json")))
                vp = label_vp(lab["rows"])
                vps.append((vp, det.get("vanishing_point") or vp))
                if a.rectified_scale is not None:
                    sps.append((bottom_spacing(lab["rows"], 40.0), bottom_spacing(det["rows"], 0.0)))
            except (OSError, ValueError, KeyError) as e:
                raise SystemExit(f"--rectified, image {i}: {e}")
    X = torch.tensor(np.stack(xs).astype(np.float32) / 255.0 - 0.5).permute(0, 3, 1, 2).contiguous()
    Y = torch.tensor(np.stack(ys))[:, None]
    WM = torch.tensor(np.stack(ws))[:, None] if ws else None
    VP = torch.tensor(vps, dtype=torch.float64) if vps else None  # (N, 2 [label, detection], 2)
    SP = torch.tensor(sps, dtype=torch.float64) if sps else None  # (N, 2 [label, detection]) px at the bottom
    if a.teacher:
        if a.norm or a.fine:
            ap.error("--teacher: the student must see the cell colours as its teachers do (not --norm or --fine)")
        if not 0.0 <= a.teacher_weight <= 1.0:
            ap.error(f"--teacher-weight {a.teacher_weight}: must lie in [0, 1]")
        with torch.no_grad():
            teachers = [load_net(f) for f in a.teacher]
            if any(t.normalise or t.fine for t in teachers):
                ap.error("--teacher: a teacher must see the cell colours as RWN1 (not an RWN2 or RWN4 file)")
            logit = sum(torch.cat([t(X[i : i + 32]) for i in range(0, len(X), 32)]) for t in teachers)
            Y = (1 - a.teacher_weight) * Y + a.teacher_weight * torch.sigmoid(logit / len(a.teacher))
    net = RowNet(a.channels, a.coords, a.fine, a.context_layers if a.context else 0)
    print("parameters", sum(p.numel() for p in net.parameters()), "images", len(X))
    batch = 16
    steps = a.epochs * ((len(X) + batch - 1) // batch)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=3e-3, total_steps=steps)
    pw = torch.tensor(3.0)
    t0 = time.time()
    for ep in range(a.epochs):
        net.train()
        perm = torch.randperm(len(X))
        total = 0.0
        for i in range(0, len(perm), batch):
            idx = perm[i : i + batch]
            x, y = X[idx].clone(), Y[idx].clone()
            if a.shadow > 0:  # in the image, before a rectification
                x = cast_shadow(x, a.shadow)
            wm = None if WM is None else WM[idx].clone()
            if VP is not None:  # the labelled rows' V or, half the time, the detector's (before mirroring)
                use_det = (torch.rand(len(idx)) < 0.5)[:, None]
                scale = None
                if SP is not None:
                    sp = torch.where(use_det[:, 0], SP[idx, 1], SP[idx, 0]) * (0.9 + 0.2 * torch.rand(len(idx)))
                    scale = (sp / a.rectified_scale[0]).clamp(1.0, a.rectified_scale[1])
                x, y = rectify(x, y, torch.where(use_det, VP[idx, 1], VP[idx, 0]), scale=scale)
            flip = (torch.rand(len(idx)) < 0.5) & (not a.no_mirror)  # mirrored fields are fields
            x[flip], y[flip] = x[flip].flip(-1), y[flip].flip(-1)
            if wm is not None:
                wm[flip] = wm[flip].flip(-1)
            if a.rotate > 0:
                x, y = rotate(x, y, a.rotate)
            if a.zoom > 1.0:
                x, y = zoom(x, y, a.zoom)
            if a.shear[0] > 0:
                x, y = shear(x, y, a.shear[0], a.shear[1])
            mid, span = (a.gain[0] + a.gain[1]) / 2, a.gain[1] - a.gain[0]
            gain = mid + span * (torch.rand(len(idx), 1, 1, 1) - 0.5)  # brighter and darker days
            x = (x + 0.5) * gain - 0.5
            if a.color[0] > 0 or a.color[1] > 0:
                x = color_jitter(x, a.color[0], a.color[1])
            if a.norm:  # each colour over its mean over the image, minus 1 (rownet.rs, RWN2)
                x = (x + 0.5) / (x + 0.5).mean((2, 3), keepdim=True).clamp(min=1e-3) - 1
            loss = F.binary_cross_entropy_with_logits(net(x), y, pos_weight=pw, weight=wm)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(idx)
        if ep % 10 == 9 or ep == a.epochs - 1:
            print(f"epoch {ep + 1}: loss {total / len(X):.4f} ({time.time() - t0:.0f} s)", flush=True)
    tag = b"RWN2" if a.norm else b"RWN3" if a.coords else b"RWN4" if a.fine else b"RWN1"
    if a.context:
        tag = b"RWN5" if a.context_layers == 2 else b"RWN6"
    write_net(a.out, tag, net)
    print("wrote", a.out)


if __name__ == "__main__":
    main()
