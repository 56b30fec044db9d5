#!/usr/bin/env python3
"""Whole-field traversals over seeds × presets × robots, and the issue's targets checked on them.

    cargo build --release -p rowpilot
    python3 tests/bench/field_sweep.py --seeds 20 --jobs 2 --speed 0.5 --out runs/sweep

Runs `rowpilot sim` once per (preset, robot, seed) with --no-record (in parallel, one process per job), keeps
every summary.json under --out (a finished run is not run again), and prints a markdown table per preset and
robot: traversal success, lateral / heading RMS (mean and worst over the seeds), and crop damage. Exits 1 if a
target is missed: success >= 95 % everywhere, Asterix never damages a crop, lateral RMS <= 1.0 cm on carrot and
lab, <= 2.0 cm on tiny, weedy and curved, heading RMS <= 0.5 deg on carrot (every seed, not only on average).
Standard library only.
"""
import argparse
import concurrent.futures as cf
import json
import math
import os
import subprocess
import sys
import time

PRESETS = ["carrot", "lab", "tiny", "weedy", "curved", "furrows"]
ROBOTS = ["dogmatix", "asterix"]
LATERAL_CM = {"carrot": 1.0, "lab": 1.0, "tiny": 2.0, "weedy": 2.0, "curved": 2.0}
HEADING_DEG = {"carrot": 0.5}


def run_one(binary, out, preset, robot, seed, speed, config=None):
    d = os.path.join(out, f"{preset}-{robot}-{seed}")
    summary = os.path.join(d, "summary.json")
    if not os.path.exists(summary):
        cmd = [binary] + (["--config", config] if config else []) + ["sim", "--robot", robot, "--field", preset, "--seed", str(seed), "--out", d,
               "--no-record", "-q"]
        if speed:
            cmd += ["--speed", str(speed)]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if not os.path.exists(summary):
            return preset, robot, seed, {"error": (p.stderr or p.stdout).strip()[-300:]}
    with open(summary) as f:
        return preset, robot, seed, json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default="target/release/rowpilot")
    ap.add_argument("--seeds", type=int, default=20, help="seeds 1..N")
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--robots", default=",".join(ROBOTS))
    ap.add_argument("--speed", type=float, default=None, help="forward speed (m/s); default: the config's")
    ap.add_argument("--config", default=None,
                    help="system configuration file for every run (default: the embedded one)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default="runs/sweep")
    a = ap.parse_args()
    if not os.path.exists(a.bin):
        sys.exit(f"{a.bin}: not found; build it with `cargo build --release -p rowpilot`")
    os.makedirs(a.out, exist_ok=True)
    jobs = [(p, r, s) for p in a.presets.split(",") for r in a.robots.split(",") for s in range(1, a.seeds + 1)]
    t0 = time.time()
    results = {}
    with cf.ThreadPoolExecutor(max_workers=a.jobs) as ex:
        futs = [ex.submit(run_one, a.bin, a.out, p, r, s, a.speed, a.config) for p, r, s in jobs]
        for i, f in enumerate(cf.as_completed(futs), 1):
            p, r, s, summary = f.result()
            results[(p, r, s)] = summary
            print(f"\r{i}/{len(jobs)} runs", end="", file=sys.stderr, flush=True)
    print(f"\r{len(jobs)} runs in {time.time() - t0:.0f} s wall ({a.jobs} jobs)", file=sys.stderr)

    missed = []
    print(f"| preset | robot | success | lateral RMS mean / worst (cm) | heading RMS mean / worst (°) | "
          f"crop damage (wheels) | caster on the row |")
    print("|---|---|---|---|---|---|---|")
    for p in a.presets.split(","):
        for r in a.robots.split(","):
            rs = [results[(p, r, s)] for s in range(1, a.seeds + 1)]
            ok = [x for x in rs if "error" not in x]
            for s, x in zip(range(1, a.seeds + 1), rs):
                if "error" in x:
                    missed.append(f"{p}/{r}/seed {s}: {x['error']}")
            succ = sum(1 for x in ok if x["success"])
            rate = succ / len(rs)
            lat = [100 * x["lateral_rms_m"] for x in ok if x["success"]]
            hd = [math.degrees(x["heading_rms_rad"]) for x in ok if x["success"]]
            wheels = sum(x["crop_damage"] - x["crop_damage_caster"] for x in ok)
            caster = sum(x["crop_damage_caster"] for x in ok)
            mean = lambda v: sum(v) / len(v) if v else float("nan")
            print(f"| {p} | {r} | {succ}/{len(rs)} ({100 * rate:.0f} %) | {mean(lat):.2f} / {max(lat, default=float('nan')):.2f} | "
                  f"{mean(hd):.2f} / {max(hd, default=float('nan')):.2f} | {wheels} | {caster} |")
            if rate < 0.95:
                fails = [f"seed {s}: {x.get('end_reason', x.get('error'))}" for s, x in zip(range(1, a.seeds + 1), rs)
                         if "error" in x or not x["success"]]
                missed.append(f"{p}/{r}: success {100 * rate:.0f} % < 95 % ({'; '.join(fails)})")
            if r == "asterix" and wheels + caster > 0:
                missed.append(f"{p}/asterix: {wheels + caster} plants damaged")
            if p in LATERAL_CM and lat and max(lat) > LATERAL_CM[p]:
                missed.append(f"{p}/{r}: lateral RMS up to {max(lat):.2f} cm > {LATERAL_CM[p]} cm")
            if p in HEADING_DEG and hd and max(hd) > HEADING_DEG[p]:
                missed.append(f"{p}/{r}: heading RMS up to {max(hd):.2f}° > {HEADING_DEG[p]}°")
    if missed:
        print("\nTargets missed:\n- " + "\n- ".join(missed))
        sys.exit(1)
    print("\nAll targets met.")


if __name__ == "__main__":
    main()
