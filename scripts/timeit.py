#!/usr/bin/env python3
"""Whole-process timing: median wall time and peak RSS of a command over repeated runs.

    python3 scripts/timeit.py [-n RUNS] [--warmup N] [--json] -- COMMAND ARGS...

Standard library only. Peak RSS comes from the kernel's rusage of each child (ru_maxrss).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def run_once(cmd):
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        sys.exit(f"timeit: command failed with exit {code}: {err.strip()}")
    return wall, usage.ru_maxrss / 1024.0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-n", "--runs", type=int, default=11)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("cmd", nargs=argparse.REMAINDER)
    a = ap.parse_args()
    cmd = a.cmd[1:] if a.cmd and a.cmd[0] == "--" else a.cmd
    if not cmd:
        sys.exit("timeit: no command given")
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
