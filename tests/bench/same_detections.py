#!/usr/bin/env python3
"""Whether two `rowpilot detect` output directories hold the same detections (every JSON equal but time_ms).

For a change meant to be only faster: run `rowpilot detect` before and after on the same images, then
    python3 tests/bench/same_detections.py BEFORE_DIR AFTER_DIR
Exits 1 and lists the images that differ.
"""
import json
import sys
from pathlib import Path


def load(p):
    d = json.loads(p.read_text())
    d.pop("time_ms", None)
    return d


def main():
    a, b = Path(sys.argv[1]), Path(sys.argv[2])
    names = sorted(p.name for p in a.glob("*.json"))
    missing = [n for n in names if not (b / n).exists()]
    differ = [n for n in names if (b / n).exists() and load(a / n) != load(b / n)]
    print(f"{len(names)} detections, {len(differ)} differ, {len(missing)} missing in {b}")
    for n in (differ + missing)[:20]:
        print("  ", n)
    sys.exit(1 if differ or missing or not names else 0)


if __name__ == "__main__":
    main()
