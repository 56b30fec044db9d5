#!/usr/bin/env python3
"""Two-fold cross-validation of the learned evidence: one per-image table in which every image was scored by a
net that has not seen it.

The shipped net (`rownet.bin`) is trained on the even half, so its scores on the odd half are unseen; the same
recipe trained on the odd half (`train_rownet.py --half odd`) scores the even half. This takes the odd rows of
the first table and the even rows of the second and writes them as one table, which `crdld_halves.py` and
`crdld_hard.py` read like any other:

    CRDLD_CSV=shipped.csv tests/bench/crdld.sh
    python3 tests/bench/train_rownet.py ../shared/data/crdld-train --half odd   # overwrites rownet.bin
    CRDLD_CSV=oddfold.csv tests/bench/crdld.sh
    git checkout crates/rowpilot-vision/src/rownet.bin
    python3 tests/bench/crdld_cv.py shipped.csv oddfold.csv cv.csv
    python3 tests/bench/crdld_halves.py cv.csv; python3 tests/bench/crdld_hard.py "cross-validated=cv.csv"
"""
import csv
import sys


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    even_trained, odd_trained, out = sys.argv[1:]
    a = {r["image"]: r for r in csv.DictReader(open(even_trained))}
    b = {r["image"]: r for r in csv.DictReader(open(odd_trained))}
    if set(a) != set(b):
        sys.exit("the two tables do not hold the same images")
    fields = list(next(iter(a.values())).keys())
    rows = [(a if int(s) % 2 == 1 else b)[s] for s in sorted(a, key=int)]
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    print(f"{len(rows)} images: odd from {even_trained}, even from {odd_trained} -> {out}")
    # The centre-row criteria on the merged table, as crdld_eval.py counts them (a missed image fails all).
    def within(r, a_max, x_max):
        try:
            return r["detected"] == "True" and float(r["d_theta"]) <= a_max and float(r["d_bottom"]) <= x_max
        except ValueError:
            return False

    n = len(rows)
    for name, a_max, x_max in (("success@(5 deg, 20 px)", 5, 20), ("within 5 deg", 5, 1e9),
                               ("within 20 px at the bottom", 1e9, 20)):
        print(f"{name:28s} {100 * sum(within(r, a_max, x_max) for r in rows) / n:5.1f} %")


if __name__ == "__main__":
    main()
