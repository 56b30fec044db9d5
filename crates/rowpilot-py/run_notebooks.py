#!/usr/bin/env python3
"""Executes every notebook in notebooks/ (so they never rot) and writes the executed copies and figures.

Usage: python run_notebooks.py [--out DIR] [--full] [NAME.ipynb ...]
Short variants by default (ROWPILOT_NB_QUICK=1); --full runs the full-length experiments. Fails (exit 1) if
any cell raises.
"""
import argparse
import os
import pathlib
import sys
import time

import nbformat
from nbclient import NotebookClient

HERE = pathlib.Path(__file__).resolve().parent


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--full", action="store_true")
    ap.add_argument("names", nargs="*")
    a = ap.parse_args()
    out = pathlib.Path(a.out or (HERE / "executed")).resolve()
    out.mkdir(parents=True, exist_ok=True)
    os.environ["ROWPILOT_NB_QUICK"] = "0" if a.full else "1"
    names = a.names or sorted(p.name for p in (HERE / "notebooks").glob("*.ipynb"))
    failed = []
    for name in names:
        nb = nbformat.read(HERE / "notebooks" / name, as_version=4)
        figs = out / pathlib.Path(name).stem
        figs.mkdir(exist_ok=True)
        os.environ["ROWPILOT_NB_OUT"] = str(figs)
        t0 = time.time()
        try:
            NotebookClient(nb, timeout=900, kernel_name="python3",
                           resources={"metadata": {"path": str(HERE / "notebooks")}}).execute()
            status = "ok"
        except Exception as e:  # report every notebook, then fail
            status = f"FAILED: {type(e).__name__}: {str(e)[-2000:]}"
            failed.append(name)
        nbformat.write(nb, out / name)
        print(f"{name}: {status} ({time.time() - t0:.1f} s)", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
