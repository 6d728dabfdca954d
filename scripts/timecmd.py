#!/usr/bin/env python3
"""Whole-process timing: median wall time and peak RSS of a command over repeated runs.

    python3 scripts/timecmd.py [-n RUNS] [--warmup N] [--json] -- COMMAND ARGS...

Standard library only (plus /usr/bin/time, when present, for peak RSS).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time


def run_once(cmd):
    """(wall seconds, peak RSS MB) of one run. The RSS comes from /usr/bin/time, whose small
    process forks the command: a child forked from Python itself would report Python's RSS for
    short runs (ru_maxrss keeps the high-water mark from before exec)."""
    with tempfile.NamedTemporaryFile("r") as rss:
        wrapped = (["/usr/bin/time", "-f", "%M", "-o", rss.name] if os.path.exists("/usr/bin/time") else []) + cmd
        start = time.perf_counter()
        proc = subprocess.run(wrapped, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        wall = time.perf_counter() - start
        if proc.returncode != 0:
            err = proc.stderr.decode(errors="replace").strip()
            sys.exit(f"timecmd: {' '.join(cmd)} failed with exit {proc.returncode}: {err}")
        text = rss.read().strip().splitlines()
    return wall, (int(text[-1]) / 1024.0 if text else float("nan"))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-n", "--runs", type=int, default=11)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("cmd", nargs=argparse.REMAINDER)
    a = ap.parse_args()
    cmd = a.cmd[1:] if a.cmd and a.cmd[0] == "--" else a.cmd
    if not cmd:
        sys.exit("timecmd: no command given")
    for _ in range(a.warmup):
        run_once(cmd)
    runs = [run_once(cmd) for _ in range(a.runs)]
    walls = [w for w, _ in runs]
    result = {
        "runs": a.runs,
        "median_s": statistics.median(walls),
        "min_s": min(walls),
        "max_s": max(walls),
        "peak_rss_mb": max(r for _, r in runs),
    }
    if a.json:
        print(json.dumps(result))
    else:
        print(f"median {result['median_s'] * 1e3:.1f} ms  (min {result['min_s'] * 1e3:.1f}, max {result['max_s'] * 1e3:.1f}, "
              f"{a.runs} runs)  peak RSS {result['peak_rss_mb']:.1f} MB")


if __name__ == "__main__":
    main()
