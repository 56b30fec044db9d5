#!/usr/bin/env python3
"""Diagnostic: our detector's second stage (comb teeth, centre row by the weighted median of its cells) with the
vanishing point taken from the labels, on upright (|row angle| <= 15 deg) and rotated CRDLD crops.

It separates the two sources of error of `--method ours`: if the true V gives X %, the rest of the gap to 100 %
is the second stage, and the gap between X and the detector's own score is the V search.

    python3 tests/bench/oracle_vp_comb.py    (numpy + opencv-python-headless; the data in ../shared)

A numpy re-implementation, close to vp.rs but not identical (ExG on 4x4 cells, Otsu, 8 px bins, 40 spacings).

It also prints, with the true V, other estimators of the centre row's bottom crossing from the same cells
(median by count instead of ExG weight, weights divided by the magnification t or sqrt(t) so near cells count
more, the mode of a smoothed histogram, a trimmed mean), and two ceilings of any line through a V that the
labels themselves set: the line from the V of the *other* labelled rows through the centre label's midpoint,
and the line from that V through the centre label's own bottom crossing (only the angle can fail). If the
estimators all sit near the median and far below the ceilings, the cells (not the estimator) limit where the
centre row can be put.
"""
import collections
import glob
import json
import math
import os
import subprocess
import sys
import tempfile

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "../../../shared/data/crdld-train")
EVAL = os.path.join(HERE, "../../../shared/bench/crdld_eval.py")


def true_vp(rows):
    lines = [np.cross([x1, y1, 1.0], [x2, y2, 1.0]) for x1, y1, x2, y2 in (r[:4] for r in rows)
             if math.hypot(x2 - x1, y2 - y1) >= 80]
    if len(lines) < 2:
        return None
    a = np.array(lines)
    a /= np.linalg.norm(a[:, :2], axis=1)[:, None]
    v = np.linalg.svd(a)[2][-1]
    return (v[0] / v[2], v[1] / v[2]) if abs(v[2]) > 1e-9 else None


def plant_cells(path):
    im = cv2.imread(path).astype(np.int32)
    b, g, r = im[:, :, 0], im[:, :, 1], im[:, :, 2]
    c = (2 * g - r - b).reshape(128, 4, 128, 4).mean(axis=(1, 3))
    t, _ = cv2.threshold(np.clip(c, 0, 255).astype(np.uint8), 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    t = max(t, 10)
    ys, xs = np.nonzero(c > t)
    x, y, w = xs * 4 + 1.5, ys * 4 + 1.5, np.minimum(c[ys, xs] - t, 10)
    k = y >= 0.1 * 512
    return x[k], y[k], w[k]


def x_at(seg, y):
    x1, y1, x2, y2 = seg[:4]
    return x1 + (x2 - x1) * (y - y1) / (y2 - y1)


def angle(x1, y1, x2, y2):
    if y2 < y1:
        x1, y1, x2, y2 = x2, y2, x1, y1
    return math.degrees(math.atan2(x2 - x1, y2 - y1))


def eligible(vx, vy, xb):
    """The evaluator's rule: the row's lowest point in the image is in the bottom quarter."""
    if 0 <= xb <= 511:
        return True
    xe = 0 if xb < 0 else 511
    return vy + (xe - vx) * (511 - vy) / (xb - vx) >= 383


def second_stage(x, y, w, vx, vy):
    k = y - vy > 0.02 * (511 - vy)
    x, y, w = x[k], y[k], w[k]
    t = (511 - vy) / (y - vy)
    xb = vx + (x - vx) * t
    edges = np.arange(-1024, 1536 + 8, 8)
    h, _ = np.histogram(xb, bins=edges, weights=w * np.minimum(t, 5))
    xc = edges[:-1] + 4
    best = (0, 0, 0)
    for s in np.exp(np.linspace(np.log(40), np.log(500), 40)):
        z = (h * np.exp(2j * np.pi * xc / s)).sum()
        if abs(z) > best[0]:
            best = (abs(z), s, np.angle(z))
    _, s, ph = best
    u0 = ph * s / (2 * np.pi)
    teeth = []
    for j in range(int(np.floor((xc[0] - u0) / s)), int(np.ceil((xc[-1] - u0) / s)) + 1):
        m = np.abs(xc - (u0 + j * s)) <= s / 3
        if h[m].sum() > 0:
            teeth.append(((h[m] * xc[m]).sum() / h[m].sum(), h[m].sum()))
    if not teeth:
        return None, None
    top = max(p[1] for p in teeth)
    el = [p[0] for p in teeth if p[1] >= 0.075 * top and eligible(vx, vy, p[0])]
    if not el:
        return None, None
    c = min(el, key=lambda v: abs(v - 255.5))
    return c, window_median(xb, w, c, s / 3)


def wmedian(v, w):
    o = np.argsort(v)
    cw = np.cumsum(w[o])
    return v[o][np.searchsorted(cw, cw[-1] / 2)]


def window_median(xb, w, start, reach):
    """The weighted median of the crossings `xb` in three shrinking windows (x0.6, never below 20 px) from
    `start`, as `center_median` in vp.rs."""
    med = start
    for _ in range(3):
        m = np.abs(xb - med) <= reach
        if w[m].sum() <= 0:
            break
        med = wmedian(xb[m], w[m])
        reach = max(0.6 * reach, 20)
    return med


def crossings(x, y, w, vx, vy, start, reach0=200.0):
    """Other estimators of the centre row's bottom crossing, each started at the comb tooth `start`."""
    k = y - vy > 0.02 * (511 - vy)
    x, y, w = x[k], y[k], w[k]
    t = (511 - vy) / (y - vy)
    xb = vx + (x - vx) * t
    out = {}
    for name, ww in (("median by count", np.ones_like(w)), ("median, w/sqrt(t)", w / np.sqrt(t)),
                     ("median, w/t", w / t)):
        out[name] = window_median(xb, ww, start, reach0 / 3)
    m = np.abs(xb - start) <= reach0 / 3
    if m.any():
        grid = np.arange(start - reach0 / 3, start + reach0 / 3, 1.0)
        dens = (w[m] * np.exp(-0.5 * ((grid[:, None] - xb[m]) / (6 * np.sqrt(t[m])))**2)).sum(1)
        out["mode (6 px kernel)"] = grid[np.argmax(dens)]
        v = np.sort(xb[m])
        out["trimmed mean (25 %)"] = v[len(v) // 4:max(len(v) // 4 + 1, 3 * len(v) // 4)].mean()
    return out


def label_ceilings(g, gt_theta):
    """Do the lines from the other rows' V through the label's midpoint / its bottom crossing pass?"""
    x1, y1, x2, y2 = g["center"][:4]
    others = [r for r in g["rows"] if r[:4] != g["center"][:4]]
    res = []
    vo = true_vp(others) if len(others) >= 2 else None
    for vv, (px, py) in ((vo, ((x1 + x2) / 2, (y1 + y2) / 2)), (vo, (x_at(g["center"], 511), 511.0))):
        if vv is None or abs(py - vv[1]) < 1e-6:
            res.append(False)
            continue
        xb = vv[0] + (px - vv[0]) * (511 - vv[1]) / (py - vv[1])
        res.append(abs(xb - x_at(g["center"], 511)) <= 20 and abs(angle(vv[0], vv[1], xb, 511) - gt_theta) <= 5)
    return res


def main():
    with tempfile.TemporaryDirectory() as gt, tempfile.TemporaryDirectory() as empty:
        subprocess.run([sys.executable, EVAL, "--labels", os.path.join(DATA, "label"), "--pred", empty,
                        "--split", "none", "--dump-gt", gt], check=True, stdout=subprocess.DEVNULL)
        ok, n = collections.Counter(), collections.Counter()
        names = {}
        census = collections.defaultdict(list)
        for f in sorted(glob.glob(os.path.join(gt, "*.json"))):
            g = json.load(open(f))
            if not g["center"]:
                continue
            stem = os.path.basename(f)[:-5]
            gt_theta = angle(*g["center"][:4])
            part = "rotated" if abs(gt_theta) > 15 else "upright"
            n[part] += 1
            v = true_vp(g["rows"])
            if v is None or v[1] > 400:
                continue
            gxb = x_at(g["center"], 511)
            cells = plant_cells(os.path.join(DATA, "image", stem + ".jpg"))
            comb, med = second_stage(*cells, *v)
            other = crossings(*cells, *v, comb) if comb is not None else {}
            for name, ok_ in zip(("ceiling: other rows' V, label midpoint", "ceiling: other rows' V, label bottom"),
                                 label_ceilings(g, gt_theta)):
                ok[(part, name)] += ok_
            names.update(other)
            if part == "upright" and med is not None:
                e = abs(med - gxb)
                if not (e <= 20 and abs(angle(v[0], v[1], med, 511) - gt_theta) <= 5):
                    bottoms = sorted(x_at(r, 511) for r in g["rows"])
                    gap = float(np.median(np.diff(bottoms))) if len(bottoms) > 1 else float("inf")
                    census["wrong tooth" if e > gap / 2 else "crossing off"].append(e)
            for name, c in (("comb teeth", comb), ("median centre", med), *other.items()):
                ok[(part, name)] += (c is not None and abs(c - gxb) <= 20
                                     and abs(angle(v[0], v[1], c, 511) - gt_theta) <= 5)
    for kind, errs in sorted(census.items()):
        print(f"true V, median centre, upright failures: {kind:12s} {len(errs):3d}  "
              f"bottom crossing off by {np.median(errs):.0f} px (median), {min(errs):.0f}-{max(errs):.0f} px")
    for part in ("upright", "rotated"):
        for name in ("comb teeth", "median centre", *names, "ceiling: other rows' V, label midpoint",
                     "ceiling: other rows' V, label bottom"):
            print(f"true V, {name:40s} {part:8s} {100 * ok[(part, name)] / max(1, n[part]):5.1f} %  ({n[part]} images)")


if __name__ == "__main__":
    main()
