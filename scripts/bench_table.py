#!/usr/bin/env python3
"""Runs every quoted benchmark and prints one table (called by scripts/bench.sh).

Each row is one whole-process command, run RUNS times: median wall time and the largest peak
RSS (from the kernel's rusage of the child), plus the frames/s and arc updates/s that the run's
report.json states for its frame stream.
"""
import argparse
import glob
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from timecmd import run_once  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
EXE = os.path.join(ROOT, "target", "release", "rigidseg")
TOOLS = os.path.join(ROOT, "target", "release", "examples", "bench_tools")
OUT = os.path.join(ROOT, "bench-out")
PY = sys.executable


def measure(cmd, runs, report=None, section=None):
    """Median wall time and peak RSS of `cmd` over `runs` runs (after one that warms the page
    cache), with the frame-stream figures its report states."""
    return add_source(measure_alternating([cmd], runs)[0], report, section)


def measure_alternating(cmds, runs):
    """measure() for commands compared side by side: their runs alternate (A B A B ...), so a
    slow spell of the machine falls on both and their ratio stays meaningful."""
    for cmd in cmds:
        run_once(cmd)  # warm the page cache
    results = [[] for _ in cmds]
    for _ in range(runs):
        for i, cmd in enumerate(cmds):
            results[i].append(run_once(cmd))
    return [{"median_s": statistics.median(w for w, _ in r), "rss_mb": max(m for _, m in r)} for r in results]


def add_source(row, report, section=None):
    """`row` with the frames/s and arc updates/s that the run's report.json states."""
    if report and os.path.exists(report):
        src = json.load(open(report))
        src = (src.get(section, {}) if section else src).get("source", {})
        row["fps"] = src.get("frames_per_second")
        row["aps"] = src.get("arc_updates_per_second")
    return row


def sh(cmd):
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def poses(d, name):
    return [os.path.join(d, f"{name}-reference.obj")] + sorted(glob.glob(os.path.join(d, f"{name}-0*.obj")))


def subdivided(cat, levels):
    d = os.path.join(OUT, f"cat-x{4 ** levels}")
    if not os.path.exists(os.path.join(d, "cat-reference.obj")):
        sh([PY, os.path.join(ROOT, "scripts", "loop_subdivide.py"), "--levels", str(levels), "-o", d] + cat)
    return poses(d, "cat")


def cracked(pose_files):
    """The poses with every face its own piece (scripts/crack_mesh.py)."""
    d = os.path.join(OUT, "cracked-" + os.path.basename(os.path.dirname(pose_files[0])))
    if not os.path.exists(os.path.join(d, os.path.basename(pose_files[0]))):
        sh([PY, os.path.join(ROOT, "scripts", "crack_mesh.py"), "-o", d] + pose_files)
    return [os.path.join(d, os.path.basename(p)) for p in pose_files]


def blended(pose_files, frames, name):
    path = os.path.join(OUT, f"{name}-{frames}.pc2")
    if not os.path.exists(path):
        sh([TOOLS, "blend", "--frames", str(frames), "-o", path] + pose_files)
    return path


BPY = os.environ.get("RIGIDSEG_BPY", "/work/venvs/bpy/bin/python")


def alembic(pose_files, frames):
    """An N-frame Alembic of the blended poses, written by Blender (scripts/abc_blend.py)."""
    path = os.path.join(OUT, f"cat-{frames}.abc")
    if not os.path.exists(path):
        sh([BPY, os.path.join(ROOT, "scripts", "abc_blend.py"), "--frames", str(frames), "-o", path] + pose_files)
    return path


def seconds(cmd, key, runs):
    """Median of the `key SECONDS` figure a bench_tools command prints."""
    vals = []
    for _ in range(runs + 1):  # the first run warms the page cache
        words = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.split()
        vals.append(float(words[words.index(key) + 1]))
    return statistics.median(vals[1:])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.path.join(ROOT, "..", "shared", "data", "sumner"))
    ap.add_argument("--runs", type=int, default=5)
    a = ap.parse_args()
    os.makedirs(OUT, exist_ok=True)
    rows = []
    abc_note = None

    only = os.environ.get("BENCH_ONLY")  # a regular expression: run only the rows it matches

    def row(label, cmd, outdir=None, section=None):
        if only and not re.search(only, label):
            return
        r = measure(cmd, a.runs, os.path.join(outdir, "report.json") if outdir else None, section)
        r["label"] = label
        rows.append(r)
        print(f"  {label}: {r['median_s'] * 1e3:.1f} ms", file=sys.stderr)

    # Issue 10's speed targets compare the rigid method (the default) with the paper's on the same
    # input: each pair is measured alternating, its paper row goes into the table where the paper
    # row stood, its rigid row into the rigid section, and the ratio into a table of its own.
    rigid_rows, ratios = {}, []

    def pair(label, cmd, outdir, rigid_label, rigid_outdir, target):
        if only and not re.search(only, label) and not re.search(only, rigid_label):
            return
        paper_cmd = cmd(outdir) + ["--method", "paper"]
        paper, rigid = measure_alternating([paper_cmd, cmd(rigid_outdir)], a.runs)
        paper["label"], rigid["label"] = label, rigid_label
        rows.append(add_source(paper, os.path.join(outdir, "report.json")))
        rigid_rows[rigid_label] = add_source(rigid, os.path.join(rigid_outdir, "report.json"))
        ratios.append((label, paper["median_s"], rigid["median_s"], target))
        print(f"  {label}: {paper['median_s'] * 1e3:.1f} ms, rigid {rigid['median_s'] * 1e3:.1f} ms", file=sys.stderr)

    o = lambda name: os.path.join(OUT, "t-" + name)  # noqa: E731
    row("demo (synthetic creature, 24 frames)", [EXE, "demo", "-o", o("demo"), "-q"], o("demo"))
    have_data = os.path.isdir(os.path.join(a.data, "cat-poses"))
    if have_data:
        cat, lion = poses(os.path.join(a.data, "cat-poses"), "cat"), poses(os.path.join(a.data, "lion-poses"), "lion")
        pair("cat, 10 OBJ poses, 14,410 tris", lambda out: [EXE, "segment", *cat, "-o", out, "-q"], o("cat"),
             "rigid: cat, 10 OBJ poses", o("rcat"), "≤ 2×")
        row("lion, 10 OBJ poses, 9,996 tris", [EXE, "segment", *lion, "-o", o("lion"), "-q", "--method", "paper"], o("lion"))
        x4, x16 = subdivided(cat, 1), subdivided(cat, 2)
        row("cat x4, 10 OBJ poses, 57,640 tris", [EXE, "segment", *x4, "-o", o("x4"), "-q", "--method", "paper"], o("x4"))
        pair("cat x16, 10 OBJ poses, 230,560 tris", lambda out: [EXE, "segment", *x16, "-o", out, "-q"], o("x16"),
             "rigid: cat x16, 10 OBJ poses", o("rx16"), "rigid < 1 s")
        if not only or re.search(only, "rigid: cat x16 cracked"):
            crx16 = cracked(x16)
            row("rigid: cat x16 cracked, 10 OBJ poses (every face apart)",
                [EXE, "segment", *crx16, "-o", o("crx16"), "-q"], o("crx16"))
        row("preview, 3 views 1600x600 (cat x16)", [EXE, "preview", o("x16"), "-o", o("x16-preview.png"), "-q"])
        row("view page (cat x16)", [EXE, "view", o("x16"), "-o", o("x16-view.html"), "-q"])
        for frames in (1000, 10000):
            pc2 = blended(cat, frames, "cat")
            row(f"cat, {frames:,} blended frames (PC2)", [EXE, "segment", pc2, "--mesh", cat[0], "-o", o(f"c{frames}"), "-q", "--method", "paper"], o(f"c{frames}"))
        pc2 = blended(x16, 1000, "cat-x16")
        pair("cat x16, 1,000 frames (PC2, 1.4 GB)", lambda out: [EXE, "segment", pc2, "--mesh", x16[0], "-o", out, "-q"],
             o("x16pc2"), "rigid: cat x16, 1,000 frames (PC2)", o("rx16pc2"), "≤ 1.5×")
        state = o("x16pc2")
        # The extra pass of `motion` over the same frames (rigid fit of every segment per frame).
        row("motion, cat x16, 1,000 frames (PC2)", [EXE, "motion", state, pc2, "-q"], state, "motion")
        row("relabel --segments 30 (cat x16)", [EXE, "relabel", state, "--segments", "30", "-o", o("rl"), "-q"])
        if os.path.exists(os.path.join(state, "report.json")):  # not when BENCH_ONLY skipped it
            t2 = json.load(open(os.path.join(state, "report.json")))["t2"]
            row("relabel --t2 auto/2 (cat x16)", [EXE, "relabel", state, "--t2", f"{t2 / 2:.3f}", "-o", o("rl2"), "-q"])
        parts = os.path.join(OUT, "parts-x16")
        shutil.rmtree(parts, ignore_errors=True)
        os.makedirs(parts)
        for i in range(40):
            first = 1 + 25 * i
            sh([EXE, "map", pc2, "--mesh", x16[0], "--frames", f"{first}-{first + 24}", "-o", os.path.join(parts, f"p{i:02}.rsp"), "-q"])
        row("map one 25-frame chunk (cat x16)", [EXE, "map", pc2, "--mesh", x16[0], "--frames", "1-25", "-o", o("one.rsp"), "-q"])
        row("reduce 40 partials (cat x16)", [EXE, "reduce", parts, "--mesh", x16[0], "-o", o("red"), "-q", "--method", "paper"], o("red"))
        # The rigid method (the default) on the same inputs (issue 10's speed targets: cat ≤ 2×
        # the paper, cat x16 with 10 poses < 1 s, cat x16 1,000 frames ≤ 1.5× the paper).
        rows.extend(r for label, r in rigid_rows.items() if label.startswith("rigid: cat, "))
        row("rigid: cat x4, 10 OBJ poses", [EXE, "segment", *x4, "-o", o("rx4"), "-q"], o("rx4"))
        rows.extend(r for label, r in rigid_rows.items() if not label.startswith("rigid: cat, "))
        row("rigid: relabel --segments 30 (cat x16)", [EXE, "relabel", o("rx16pc2"), "--segments", "30", "-o", o("rrl"), "-q"])
        row("rigid: reduce 40 partials (cat x16)", [EXE, "reduce", parts, "--mesh", x16[0], "-o", o("rred"), "-q"], o("rred"))
        # The page fits the levels within 12 of the written count (--fitted-levels).
        if os.path.exists(os.path.join(o("rx16"), "state.rsg")):
            row("rigid: view page (cat x16)", [EXE, "view", o("rx16"), "-o", o("rx16-view.html"), "-q"])
        if os.path.exists(BPY):
            for frames in (10, 10000):
                abc = alembic(cat, frames)
                row(f"cat, {frames:,} blended frames (Alembic)", [EXE, "segment", abc, "-o", o(f"a{frames}"), "-q"], o(f"a{frames}"))
            abc = alembic(cat, 10000)
            read_s = seconds([TOOLS, "read", abc], "read_seconds", a.runs)
            frames_s = seconds([TOOLS, "frames", abc], "frames_seconds", a.runs)
            abc_note = (f"Alembic reader alone over cat-10000.abc ({os.path.getsize(abc) / 1e6:,.0f} MB): "
                        f"`bench_tools frames` {frames_s:.3f} s, `bench_tools read` (read() of the file) {read_s:.3f} s, "
                        f"ratio {frames_s / read_s:.2f}")
        else:
            print(f"bench: no bpy at {BPY} (set RIGIDSEG_BPY): no Alembic rows", file=sys.stderr)
    else:
        print(f"bench: {a.data} not found: only the synthetic rows", file=sys.stderr)

    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
    print(f"\nMachine: {os.cpu_count()} cores, {cpu}, {platform.system()} {platform.release()}; medians of {a.runs} runs "
          f"(`RUNS={a.runs} bash scripts/bench.sh`)\n")
    print("| job | median | peak RSS | frames/s | arc updates/s |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for r in rows:
        fps = f"{r['fps']:,.0f}" if r.get("fps") else "–"
        aps = f"{r['aps'] / 1e6:,.1f} M" if r.get("aps") else "–"
        t = r["median_s"]
        ts = f"{t * 1e3:.1f} ms" if t < 10 else f"{t:.2f} s"
        print(f"| {r['label']} | {ts} | {r['rss_mb']:.1f} MB | {fps} | {aps} |")
    if abc_note:
        print(f"\n{abc_note}")
    if ratios:
        print("\nRigid method (the default) against `--method paper`, runs alternating:\n")
        print("| input | paper | rigid | ratio | target |")
        print("| --- | ---: | ---: | ---: | --- |")
        for label, p, r, target in ratios:
            fmt = lambda t: f"{t * 1e3:.1f} ms" if t < 10 else f"{t:.2f} s"  # noqa: E731
            print(f"| {label} | {fmt(p)} | {fmt(r)} | {r / p:.2f}× | {target} |")


if __name__ == "__main__":
    main()
