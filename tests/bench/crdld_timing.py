#!/usr/bin/env python3
"""Detection time per CRDLD image, robust to a noisy VM: `rowpilot detect` run ROUNDS times per configuration,
the configurations alternating, and each image's minimum over the rounds (the JSON's `time_ms`: detection
only, decode excluded).

    cargo build --release -p rowpilot
    python3 tests/bench/crdld_timing.py [--rounds 3] [--images DIR] [--exe-for NAME=EXE] [NAME=[CONFIG.toml][,WEIGHTS...]] ...

`NAME=` (nothing after the `=`) runs the built-in defaults; `NAME=FILE` runs `--config FILE`; weight files
after commas run as `--rownet` (e.g. `single=,crates/rowpilot-vision/src/rownet.bin`: the defaults with one
net instead of the embedded pair); with no arguments: `default=` and `learned=` (a temporary `evidence =
"learned"` file). For each configuration it
prints the mean of each round's mean (what one run reports) and, per image over the rounds, the minimum's
mean, median and 95th percentile, the share of images over 2 ms, and the mean by the evidence the detection
used (the JSON's `evidence`: `exg`, `learned`). `--exe-for NAME=EXE` (repeatable) runs configuration NAME with
another build of rowpilot (e.g. a copy of the binary before a change: `--exe-for before=/tmp/rowpilot-old
before= after=` compares two builds in one run). Standard library only.
"""
import argparse, json, os, statistics, subprocess, sys, tempfile

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "../..")


def run(exe, images, config, weights, out):
    cmd = [exe, "detect", images, "--out", out]
    if config:
        cmd += ["--config", config]
    for w in weights:
        cmd += ["--rownet", w]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    res = {}
    for f in os.listdir(out):
        if f.endswith(".json"):
            d = json.load(open(os.path.join(out, f)))
            res[f] = (d["time_ms"], d.get("evidence"))
    return res


def pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(q * len(v)))]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("configs", nargs="*", metavar="NAME=CONFIG")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--images", default=os.path.join(ROOT, "../shared/data/crdld-train/image"))
    ap.add_argument("--exe", default=os.path.join(ROOT, "target/release/rowpilot"))
    ap.add_argument("--exe-for", action="append", default=[], metavar="NAME=EXE",
                    help="run configuration NAME with this binary instead of --exe")
    a = ap.parse_args()
    if a.rounds < 1:
        ap.error("--rounds must be at least 1")
    exes = {}
    for s in a.exe_for:
        name, sep, exe = s.partition("=")
        if not sep or not name or not exe:
            ap.error(f"--exe-for {s!r}: expected NAME=EXE")
        exes[name] = os.path.abspath(exe)
    for exe in {a.exe, *exes.values()}:
        if not os.access(exe, os.X_OK):
            sys.exit(f"{exe}: not an executable (cargo build --release -p rowpilot)")
    with tempfile.TemporaryDirectory() as tmp:
        specs = a.configs
        if not specs:
            learned = os.path.join(tmp, "learned.toml")
            open(learned, "w").write('evidence = "learned"\n')
            specs = ["default=", f"learned={learned}"]
        configs = []
        for s in specs:
            name, sep, rest = s.partition("=")
            if not sep or not name or name in {c[0] for c in configs}:
                ap.error(f"{s!r}: expected NAME=[CONFIG.toml][,WEIGHTS...] with a new NAME")
            path, *weights = rest.split(",")
            configs.append((name, os.path.abspath(path) if path else None, [os.path.abspath(w) for w in weights]))
        unknown = set(exes) - {c[0] for c in configs}
        if unknown:
            ap.error(f"--exe-for names no configuration: {', '.join(sorted(unknown))}")
        times = {n: [] for n, _, _ in configs}
        for r in range(a.rounds):
            for name, cfg, weights in configs:
                out = os.path.join(tmp, f"{name}.{r}")
                times[name].append(run(exes.get(name, a.exe), a.images, cfg, weights, out))
        for name, _, _ in configs:
            rounds = times[name]
            files = sorted(rounds[0])
            best = [min(rd[f][0] for rd in rounds) for f in files]
            per_round = [statistics.mean(v[0] for v in rd.values()) for rd in rounds]
            by_ev = {}
            for f, t in zip(files, best):
                by_ev.setdefault(rounds[0][f][1], []).append(t)
            ev = ", ".join(f"{e} {statistics.mean(v):.3f} ms ({len(v)})" for e, v in sorted(by_ev.items(), key=str))
            print(f"{name}: {len(files)} images; round means "
                  + " / ".join(f"{m:.3f}" for m in per_round)
                  + f" ms; per-image minimum of {a.rounds}: mean {statistics.mean(best):.3f}, median "
                  f"{statistics.median(best):.3f}, 95th percentile {pct(best, 0.95):.3f} ms, "
                  f"{100 * sum(t > 2.0 for t in best) / len(best):.1f} % over 2 ms; by evidence: {ev}")


if __name__ == "__main__":
    main()
