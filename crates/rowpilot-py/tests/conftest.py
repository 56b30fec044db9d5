import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


def _cli():
    env = os.environ.get("ROWPILOT_BIN")
    if env:
        return env
    for p in (REPO / "target" / "release" / "rowpilot", REPO / "target" / "debug" / "rowpilot"):
        if p.exists():
            return str(p)
    found = shutil.which("rowpilot")
    if found:
        return found
    pytest.skip("the rowpilot binary is not built (cargo build --release -p rowpilot or set ROWPILOT_BIN)")


@pytest.fixture(scope="session")
def cli():
    return _cli()


def synthetic_field(w=320, h=240, rows=5, seed=0):
    """A perspective field: green plant blobs along lines through a vanishing point above the image."""
    rng = np.random.default_rng(seed)
    img = np.empty((h, w, 3), np.uint8)
    img[...] = (110, 85, 60)
    img = np.clip(img.astype(int) + rng.integers(-12, 12, size=img.shape), 0, 255).astype(np.uint8)
    vx, vy = w / 2 + 10, -0.6 * h
    spacing = w / 3.0
    for k in range(rows):
        xb = w / 2 + (k - rows // 2) * spacing
        for t in np.linspace(0.15, 1.0, 40):
            y = vy + t * (h - 1 - vy)
            if y < 0:
                continue
            x = vx + t * (xb - vx)
            r = max(1, int(5 * t))
            y0, y1 = int(max(0, y - r)), int(min(h, y + r + 1))
            x0, x1 = int(max(0, x - r)), int(min(w, x + r + 1))
            if x0 < x1 and y0 < y1:
                img[y0:y1, x0:x1] = (40, 170, 40)
    return img


def run_cli(cli, *args, check=True, **kw):
    return subprocess.run([cli, *args], check=check, capture_output=True, text=True, **kw)
