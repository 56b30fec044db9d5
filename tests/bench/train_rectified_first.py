#!/usr/bin/env python3
"""Session 29's first recipe of the rectified pass's net (crates/rowpilot-vision/JOURNAL.md, "Session 29"; not shipped: the shipped one is
`train_rownet.py --context --rectified GT DET`). The context net (RWN5) trained on full-resolution images warped
with cv2.remap about the labelled rows' vanishing point only (every line through V vertical, rows magnified more
than 8x grey), the labels warped alike, then area-resized to the 128 x 128 cell grid; each crop mirrored half the
time and sheared about the bottom row by up to +-0.03 (a small V error). rownet.rs warps cells, not pixels, so
these nets run with a slightly different input than they were trained on; the blocked folds' 74.4 % / upright
82.1 % in crates/rowpilot-vision/JOURNAL.md come from these nets run that way (`rowpilot detect --rownet-rectified OUT`).

    python3 tests/bench/train_rectified_first.py ../shared/data/crdld-train GT_DIR BLOCK OUT.bin [EPOCHS]

GT_DIR: `crdld_eval.py --dump-gt`; BLOCK: the block of `--leave-out-block` to leave out (-1: none).
Needs numpy, opencv-python-headless and torch.
"""
import json, os, sys, time

import cv2
import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from train_rownet import RowNet, label_vp, write_net, RECTIFIED_MAX_T  # noqa: E402

BOTTOM = 511.0


def maps(vp, n=512):
    vx, vy = vp
    ys = np.arange(n, dtype=np.float64)
    den = ys - vy
    t = np.where(den > 0, (BOTTOM - vy) / np.maximum(den, 1e-9), np.inf)
    mx = vx + (np.arange(n, dtype=np.float64)[None, :] - vx) / t[:, None]
    my = np.repeat(ys[:, None], n, 1)
    mx[~(t <= RECTIFIED_MAX_T)] = -1e4
    return mx.astype(np.float32), my.astype(np.float32)


def main():
    if len(sys.argv) not in (5, 6):
        raise SystemExit(__doc__)
    data, gt, blk, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    epochs = int(sys.argv[5]) if len(sys.argv) > 5 else 150
    torch.manual_seed(0); np.random.seed(0); torch.set_num_threads(2)
    n = len([f for f in os.listdir(os.path.join(data, "image")) if f.endswith(".jpg")])
    xs, ys = [], []
    for i in (i for i in range(n) if i * 4 // n != blk):
        vp = label_vp(json.load(open(os.path.join(gt, f"{i}.json")))["rows"])
        mx, my = maps(vp)
        im = np.ascontiguousarray(cv2.imread(os.path.join(data, "image", f"{i}.jpg"))[:, :, ::-1])
        lab = cv2.resize(cv2.imread(os.path.join(data, "label", f"{i}.jpg"), 0), (512, 512), interpolation=cv2.INTER_LINEAR)
        w = cv2.remap(im, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(128, 128, 128))
        wl = cv2.remap(lab, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        xs.append(cv2.resize(w, (128, 128), interpolation=cv2.INTER_AREA))
        ys.append(cv2.resize((wl > 128).astype(np.float32), (128, 128), interpolation=cv2.INTER_AREA))
    X = torch.tensor(np.stack(xs).astype(np.float32) / 255.0 - 0.5).permute(0, 3, 1, 2).contiguous()
    Y = torch.tensor(np.stack(ys))[:, None]
    net = RowNet(16, False, False, 2)
    batch = 16
    steps = epochs * ((len(X) + batch - 1) // batch)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=3e-3, total_steps=steps)
    pw, t0 = torch.tensor(3.0), time.time()

    def shear_bottom(x, y, k):  # x_in = x_out + k (1 - y_out), normalised: the bottom row stays put
        one, zero = torch.ones(len(x)), torch.zeros(len(x))
        m = torch.stack([torch.stack([one, -k, k], 1), torch.stack([zero, one, zero], 1)], 1)
        gx = F.affine_grid(m, list(x.shape), align_corners=False)
        gy = F.affine_grid(m, list(y.shape), align_corners=False)
        return (F.grid_sample(x, gx, align_corners=False, padding_mode="border"),
                F.grid_sample(y, gy, align_corners=False))

    for ep in range(epochs):
        perm, total = torch.randperm(len(X)), 0.0
        for i in range(0, len(perm), batch):
            idx = perm[i:i + batch]
            x, y = X[idx].clone(), Y[idx].clone()
            flip = torch.rand(len(idx)) < 0.5
            x[flip], y[flip] = x[flip].flip(-1), y[flip].flip(-1)
            x, y = shear_bottom(x, y, (torch.rand(len(idx)) * 2 - 1) * 0.03)
            x = (x + 0.5) * (1.0 + 0.3 * (torch.rand(len(idx), 1, 1, 1) - 0.5)) - 0.5
            loss = F.binary_cross_entropy_with_logits(net(x), y, pos_weight=pw)
            opt.zero_grad(); loss.backward(); opt.step(); sched.step()
            total += loss.item() * len(idx)
        if ep % 10 == 9:
            print(f"epoch {ep + 1}: loss {total / len(X):.4f} ({time.time() - t0:.0f} s)", flush=True)
    write_net(out, b"RWN5", net)
    print("wrote", out)


if __name__ == "__main__":
    main()
