#!/usr/bin/env python3
"""USD pipeline benchmark: whole-process time against usd-core's own cost of reading the points.

    .venv/bin/python scripts/bench_usd.py [--runs 5] [--out bench-out/usd] [--rigidseg target/release/rigidseg]

Generates (once) a 329,400-triangle tube chain with 100 points time samples as a usdc, then
times each command --runs times (wall clock, whole process, page cache warm) and prints medians:

    read     python: open the stage, Get() every points sample into numpy (usd-core's own cost)
    dump     scripts/usd_dump.py STAGE --prim P -o /dev/null
    segment  rigidseg segment --dump FILE (the Rust side alone, dump file pre-written)
    whole    rigidseg segment STAGE --prim P -o OUT --usd-out labels.usdc (dump pipe + segment + layer)
"""

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

SIDES, RINGS, SAMPLES, LINKS = 300, 550, 100, 3
PRIM = "/World/Tube"
HERE = os.path.dirname(os.path.abspath(__file__))


def tube_frames():
    """Rest points of a tube along x (LINKS units long) and a function posing it at sample t."""
    x = np.repeat(np.linspace(0.0, LINKS, RINGS), SIDES)
    phi = np.tile(np.linspace(0.0, 2 * np.pi, SIDES, endpoint=False), RINGS)
    rest = np.stack([x, 0.2 * np.cos(phi), 0.2 * np.sin(phi)], axis=1)
    # Smooth skinning weight of link j over x: 1 on the link, blended 0.1 either side of joints.
    ramps = [np.clip((x - j + 0.1) / 0.2, 0.0, 1.0) for j in range(1, LINKS)]

    def pose(t):
        p = rest.copy()
        for j in range(LINKS - 1, 0, -1):
            # Bend everything beyond joint j about z, weighted by how far past the joint it is.
            angle = 0.6 * np.sin(2 * np.pi * t / 24 + 1.3 * j) * ramps[j - 1]
            dx, dy = p[:, 0] - j, p[:, 1]
            c, s = np.cos(angle), np.sin(angle)
            p[:, 0], p[:, 1] = j + c * dx - s * dy, s * dx + c * dy
        return p.astype(np.float32)

    return pose


def generate(path):
    from pxr import Usd, UsdGeom, Vt
    stage = Usd.Stage.CreateNew(path)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(SAMPLES)
    UsdGeom.Xform.Define(stage, "/World")
    mesh = UsdGeom.Mesh.Define(stage, PRIM)
    r, s = np.meshgrid(np.arange(RINGS - 1), np.arange(SIDES), indexing="ij")
    a = (r * SIDES + s).ravel()
    b = (r * SIDES + (s + 1) % SIDES).ravel()
    tris = np.concatenate([np.stack([a, a + SIDES, b + SIDES], 1), np.stack([a, b + SIDES, b], 1)])
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(tris), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(tris.astype(np.int32).ravel()))
    points, pose = mesh.CreatePointsAttr(), tube_frames()
    for t in range(1, SAMPLES + 1):
        points.Set(Vt.Vec3fArray.FromNumpy(pose(t)), Usd.TimeCode(t))
    stage.GetRootLayer().Save()
    return len(tris)


READ = """
import sys, numpy as np
from pxr import Usd, UsdGeom
stage = Usd.Stage.Open(sys.argv[1])
attr = UsdGeom.Mesh(stage.GetPrimAtPath(sys.argv[2])).GetPointsAttr()
total = 0.0
for t in attr.GetTimeSamples():
    total += float(np.asarray(attr.Get(Usd.TimeCode(t)), dtype="<f4")[0, 0])
"""


def median_seconds(cmd, runs, env):
    """Median wall seconds, and median CPU seconds (user + system, all child processes): on a
    shared machine the CPU figure is the steadier one."""
    walls, cpus = [], []
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
        walls.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return statistics.median(walls), statistics.median(cpus), walls


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--out", default=os.path.join(HERE, "..", "bench-out", "usd"))
    parser.add_argument("--rigidseg", default=os.path.join(HERE, "..", "target", "release", "rigidseg"))
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    stage = os.path.join(args.out, "tube330k.usdc")
    if not os.path.exists(stage):
        print(f"generating {stage} ...", flush=True)
        print(f"  {generate(stage)} triangles, {SAMPLES} samples", flush=True)
    dump = os.path.join(args.out, "tube330k.dump")
    py = sys.executable
    subprocess.run([py, os.path.join(HERE, "usd_dump.py"), stage, "--prim", PRIM, "-o", dump], check=True)
    env = dict(os.environ, RIGIDSEG_PYTHON=py)
    seg_out, whole_out = os.path.join(args.out, "seg"), os.path.join(args.out, "whole")
    commands = {
        "read": [py, "-c", READ, stage, PRIM],
        "dump": [py, os.path.join(HERE, "usd_dump.py"), stage, "--prim", PRIM, "-o", os.devnull],
        "segment": [args.rigidseg, "segment", "--dump", dump, "-o", seg_out, "-q"],
        "whole": [args.rigidseg, "segment", stage, "--prim", PRIM, "-o", whole_out,
                  "--usd-out", os.path.join(args.out, "labels.usdc"), "-q"],
    }
    print(f"stage {os.path.getsize(stage) / 1e6:.0f} MB, dump {os.path.getsize(dump) / 1e6:.0f} MB, "
          f"{args.runs} runs each, {os.cpu_count()} cores")
    wall, cpu = {}, {}
    for name, cmd in commands.items():
        wall[name], cpu[name], runs = median_seconds(cmd, args.runs, env)
        print(f"  {name:8s} median wall {wall[name]:6.2f} s  cpu {cpu[name]:6.2f} s   "
              f"runs {' '.join(f'{t:.2f}' for t in runs)}", flush=True)
    print(f"whole / read: wall {wall['whole'] / wall['read']:.2f}, cpu {cpu['whole'] / cpu['read']:.2f}; "
          f"read + dump-side overhead + segment + layer = whole")


if __name__ == "__main__":
    main()
