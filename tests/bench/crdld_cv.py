#!/usr/bin/env python3
"""Cross-validation of the learned evidence: one per-image table in which every image was scored by a net that
has not seen it.

    python3 tests/bench/crdld_cv.py [--blocked] OUT.csv TABLE_0 ... TABLE_{K-1}

With K tables (K folds), image i is taken from TABLE_{i % K}, which must come from a net trained without the
images i % K == k: for two folds the nets of `train_rownet.py --half odd` (TABLE_0) and `--half even`
(TABLE_1); for four, those of `--leave-out-quarter 0 ... 3`. Each table is `crdld.sh`'s per-image table with
that net run through `--rownet` (one net alone; absolute paths, since crdld.sh runs from the repository's
root). Do not embed a fold's net in place of a shipped file: the embedded net (rownet_context.bin since session
27) and the earlier ones (rownet_student.bin, rownet.bin, rownet_seed1.bin) were trained on all images. So was
the rectified pass's net (rownet_rectified.bin, on by default since session 29): a fold also needs its own
rectified net (`train_rownet.py --context --rectified GT DET --leave-out-block B`, crates/rowpilot-vision/JOURNAL.md, session 29) given as
`--rownet-rectified`, or the pass switched off (`rectified = false` in the configuration) to score the plain net.

    printf 'evidence = "learned"\n' > /tmp/learned.toml
    for q in 0 1 2 3; do
        python3 tests/bench/train_rownet.py ../shared/data/crdld-train --leave-out-quarter $q --out /tmp/q$q.bin
        CRDLD_CSV=q$q.csv tests/bench/crdld.sh --config /tmp/learned.toml --rownet /tmp/q$q.bin
    done
    python3 tests/bench/crdld_cv.py cv4.csv q0.csv q1.csv q2.csv q3.csv
    python3 tests/bench/crdld_halves.py cv4.csv; python3 tests/bench/crdld_hard.py "4-fold=cv4.csv"

The shipped evidence is an ensemble of two seeds (since session 19); its folds come from both seeds' nets
trained without the block, given as two `--rownet` files (the same /tmp/learned.toml):

    for b in 0 1 2 3; do
        python3 tests/bench/train_rownet.py ../shared/data/crdld-train --leave-out-block $b --out /tmp/s0_b$b.bin
        python3 tests/bench/train_rownet.py ../shared/data/crdld-train --leave-out-block $b --seed 1 \
            --out /tmp/s1_b$b.bin
        CRDLD_CSV=b$b.csv tests/bench/crdld.sh --config /tmp/learned.toml --rownet /tmp/s0_b$b.bin \
            --rownet /tmp/s1_b$b.bin
    done
    python3 tests/bench/crdld_cv.py --blocked ens.csv b0.csv b1.csv b2.csv b3.csv

With `--blocked`, image i of n is taken from TABLE_{i * K // n} (contiguous blocks of indices, the nets of
`train_rownet.py --leave-out-block 0 ... 3`): neighbouring indices often come from the same field, so the
interleaved folds share fields between training and scoring, the blocked ones mostly do not.

The merged table is read by `crdld_halves.py` and `crdld_hard.py` like any other.
"""
import csv
import sys


def within(r, a_max, x_max):
    """The centre-row criteria as crdld_eval.py counts them (a missed image fails all)."""
    try:
        return r["detected"] == "True" and float(r["d_theta"]) <= a_max and float(r["d_bottom"]) <= x_max
    except ValueError:
        return False


def main():
    args = sys.argv[1:]
    blocked = args[:1] == ["--blocked"]
    if blocked:
        args = args[1:]
    if len(args) < 3:
        sys.exit(__doc__)
    out, names = args[0], args[1:]
    if not out.endswith(".csv"):
        sys.exit(f"the output table {out} should end in .csv (the first argument is the output)")
    tables = [{r["image"]: r for r in csv.DictReader(open(n))} for n in names]
    for n, t in zip(names, tables):
        if set(t) != set(tables[0]):
            sys.exit(f"{n} does not hold the same images as {names[0]}")
    k = len(tables)
    fields = list(next(iter(tables[0].values())).keys())
    n = len(tables[0])
    fold = (lambda i: i * k // n) if blocked else (lambda i: i % k)
    rows = [tables[fold(int(s))][s] for s in sorted(tables[0], key=int)]
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    which = "i * {k} // {n} == {j}" if blocked else "i % {k} == {j}"
    print(f"{n} images, {k} {'blocked ' if blocked else ''}folds: "
          + ", ".join(which.format(k=k, n=n, j=j) + f" from {t}" for j, t in enumerate(names)) + f" -> {out}")
    for name, a_max, x_max in (("success@(5 deg, 20 px)", 5, 20), ("within 5 deg", 5, 1e9),
                               ("within 20 px at the bottom", 1e9, 20)):
        print(f"{name:28s} {100 * sum(within(r, a_max, x_max) for r in rows) / n:5.1f} %")


if __name__ == "__main__":
    main()
