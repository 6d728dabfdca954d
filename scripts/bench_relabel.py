#!/usr/bin/env python3
"""Benchmark `rigidseg relabel` (whole process, including loading state.rsg and writing labels)
on the Loop-subdivided cat: 230,560 triangles at --levels 2.

    python3 scripts/bench_relabel.py [--data ../shared/data/sumner] [--levels 2] [--runs 21]

Builds the release binary, subdivides cat-poses into bench-out/ (once), segments it (once), then
runs each relabel command --runs times and prints medians: wall time of the process, its CPU
time (user + system; on a shared machine wall time also counts waiting for a core) and the stages
relabel records in report.json (state load, labels, vertex labels).
"""
import argparse
import glob
import json
import os
import resource
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(cmd):
    subprocess.run(cmd, check=True, cwd=ROOT)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.path.join(ROOT, "..", "shared", "data", "sumner"))
    ap.add_argument("--levels", type=int, default=2)
    ap.add_argument("--runs", type=int, default=21)
    args = ap.parse_args()

    poses = sorted(glob.glob(os.path.join(args.data, "cat-poses", "cat-*.obj")))
    if not poses:
        sys.exit(f"{args.data}: no cat-poses/cat-*.obj")
    run(["cargo", "build", "--release", "--quiet"])
    exe = os.path.join(ROOT, "target", "release", "rigidseg")
    mesh_dir = os.path.join(ROOT, "bench-out", f"cat-loop{args.levels}")
    if not glob.glob(os.path.join(mesh_dir, "*.obj")):
        run([sys.executable, os.path.join(ROOT, "scripts", "loop_subdivide.py"), "--levels", str(args.levels), "-o", mesh_dir] + poses)
    out = os.path.join(ROOT, "bench-out", f"cat-loop{args.levels}-seg")
    run([exe, "segment", "-q", "-o", out] + sorted(glob.glob(os.path.join(mesh_dir, "*.obj"))))
    with open(os.path.join(out, "report.json")) as f:
        base = json.load(f)
    copy = out + "-relabelled"
    commands = [
        [exe, "relabel", out, "--segments", str(base["d2"] + 9), "-q"],
        [exe, "relabel", out, "--segments", str(base["d2"]), "-q"],
        [exe, "relabel", out, "--t2", f"{base['t2'] / 2:.3f}", "-q"],
        [exe, "relabel", out, "--segments", str(base["d2"] + 9), "-o", copy, "-q"],
    ]
    print(f"mesh: {base['faces']} faces, {base['vertices']} vertices; d1 = {base['d1']}, d2 = {base['d2']}, "
          f"state.rsg {os.path.getsize(os.path.join(out, 'state.rsg')) / 1e6:.1f} MB; {args.runs} runs each, medians")
    print(f"{'command':<60} {'wall ms':>8} {'cpu ms':>7} {'load':>7} {'labels':>7} {'vertex':>7}")
    for cmd in commands:
        walls, cpus, stages = [], [], {"load_state": [], "labels": [], "vertex_labels": []}
        for _ in range(args.runs):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = time.perf_counter()
            subprocess.run(cmd, check=True)
            walls.append(time.perf_counter() - t)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
            target = cmd[cmd.index("-o") + 1] if "-o" in cmd else out
            with open(os.path.join(target, "report.json")) as f:
                seconds = json.load(f)["seconds"]
            for k in stages:
                stages[k].append(seconds[k])
        shown = " ".join(os.path.relpath(c, ROOT) if os.path.isabs(c) else c for c in cmd[1:])
        ms = lambda v: f"{1e3 * statistics.median(v):7.1f}"
        print(f"{shown:<60} {ms(walls):>8} {ms(cpus)} {ms(stages['load_state'])} {ms(stages['labels'])} {ms(stages['vertex_labels'])}")
    # Leave the directory as segment wrote it.
    run([exe, "relabel", out, "--segments", str(base["d2"]), "-q"])


if __name__ == "__main__":
    main()
