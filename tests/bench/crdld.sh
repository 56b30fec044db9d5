#!/usr/bin/env bash
# Scores `rowpilot detect` on the CRDLD training split with the shared evaluator.
# Usage: [CRDLD_CSV=per_image.csv] tests/bench/crdld.sh [extra rowpilot-detect args, e.g. --config vision.toml]
# CRDLD_CSV keeps the evaluator's per-image table (e.g. for tests/bench/crdld_cv.py).
# Needs numpy and opencv-python-headless for the evaluator (measurement tooling only); they are installed into a
# private venv on first use. The images are never copied into the repository.
set -euo pipefail
csv_out="${CRDLD_CSV:+$(realpath -m "$CRDLD_CSV")}"   # relative to the caller's directory
cd "$(dirname "$0")/../.."
data=../shared/data/crdld-train
venv="${TMPDIR:-/tmp}/rowpilot-bench-venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check numpy opencv-python-headless
cargo build --release -p rowpilot
pred="$(mktemp -d)"
./target/release/rowpilot detect "$data/image" --out "$pred" "$@"
"$venv/bin/python" ../shared/bench/crdld_eval.py --labels "$data/label" --pred "$pred" --split none --per-image "$pred/per_image.csv"
# The tuning half (even indices), the validation half (odd), upright vs rotated crops.
"$venv/bin/python" tests/bench/crdld_halves.py "$pred/per_image.csv"
# The hardest images (small crops, dense cover, shadows), measured from the images themselves.
"$venv/bin/python" tests/bench/crdld_hard.py "this run=$pred/per_image.csv"
if [ -n "$csv_out" ]; then cp "$pred/per_image.csv" "$csv_out"; fi
rm -rf "$pred"
