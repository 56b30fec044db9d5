#!/usr/bin/env python3
"""Our RGB -> HSV against OpenCV's cvtColor(COLOR_RGB2HSV) on all 2^24 colours (needs numpy, opencv-python-headless).

    python3 tests/bench/hsv_vs_opencv.py     # prints the number of colours that differ (0 expected)
"""
import os
import subprocess
import sys
import tempfile

import cv2
import numpy as np

root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
with tempfile.TemporaryDirectory() as d:
    path = os.path.join(d, "hsv.bin")
    subprocess.run(["cargo", "test", "--release", "-q", "-p", "rowpilot-vision", "--test", "hsv_dump", "--",
                    "--ignored"], cwd=root, check=True, env=dict(os.environ, ROWPILOT_HSV_DUMP=path))
    ours = np.fromfile(path, np.uint8).reshape(4096, 4096, 3)
r, g, b = np.meshgrid(np.arange(256), np.arange(256), np.arange(256), indexing="ij")
rgb = np.stack([r, g, b], -1).astype(np.uint8).reshape(4096, 4096, 3)
cv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
diff = int((cv != ours).any(-1).sum())
print(f"colours whose HSV differs from OpenCV's: {diff} of {256 ** 3}")
sys.exit(1 if diff else 0)
