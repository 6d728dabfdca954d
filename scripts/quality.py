#!/usr/bin/env python3
"""The quality table: the paper's method, the default method and Dem Bones on sets with truth.

A set is a folder with rest.obj, poses/*.obj and gt_vertex_labels.txt (as ../shared/data/gt/*).
Every row is scored by `rigidseg eval --on vertex` against the truth; Dem Bones is given the
truth's bone count (the labels it uses). Prints a Markdown table and writes quality.json.

    python3 scripts/quality.py ../shared/data/gt/* [--dembones-python .venv-peers/bin/python]
"""
import argparse
import glob
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
EXE = os.path.join(ROOT, "target", "release", "rigidseg")


def run(cmd):
    start = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return time.perf_counter() - start, out


def score(outdir, truth, predicted=None):
    cmd = [EXE, "eval", outdir, "--truth", truth, "--on", "vertex", "--json"]
    if predicted:
        cmd += ["--predicted", predicted]
    e = json.loads(run(cmd)[1])
    return {"ari": e["ari"], "coverage": e["coverage"]["mean"], "purity": e["purity"]["mean"],
            "segments": e["segments"]["predicted"]}


def one_set(folder, work, dembones_python):
    rest = os.path.join(folder, "rest.obj")
    poses = sorted(glob.glob(os.path.join(folder, "poses", "*.obj")))
    truth = os.path.join(folder, "gt_vertex_labels.txt")
    bones = len({int(x) for x in open(truth).read().split() if int(x) >= 0})
    rows = {}
    for name, flags in [("paper", ["--method", "paper"]), ("default", [])]:
        out = os.path.join(work, name)
        secs, _ = run([EXE, "segment", rest, *poses, "-o", out, "-q", *flags])
        rows[name] = dict(score(out, truth), seconds=secs)
        at = out + f"-at-{bones}"
        try:
            secs2, _ = run([EXE, "relabel", out, "--segments", str(bones), "-o", at])
        except subprocess.CalledProcessError as e:
            # A mesh of more separate pieces than bones: the paper's method cannot go that low.
            print(f"quality.py: {folder}: {name} at {bones}: {e.stderr.strip()}", file=sys.stderr)
            continue
        rows[f"{name} at {bones}"] = dict(score(at, truth), seconds=secs + secs2)
    if dembones_python:
        labels = os.path.join(work, "dembones.txt")
        secs, _ = run([dembones_python, os.path.join(ROOT, "scripts", "peers", "dembones.py"),
                       rest, *poses, "--bones", str(bones), "-o", labels])
        rows[f"Dem Bones ({bones} bones)"] = dict(score(os.path.join(work, "paper"), truth, labels),
                                               seconds=secs)
    return {"faces": sum(1 for l in open(rest) if l.startswith("f ")), "bones": bones,
            "poses": len(poses), "rows": rows}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sets", nargs="+")
    ap.add_argument("--dembones-python", help="a Python with py-dem-bones (omit to skip the peer)")
    ap.add_argument("--json", default="quality.json")
    args = ap.parse_args()
    if not os.access(EXE, os.X_OK):
        sys.exit("quality.py: build first: cargo build --release")
    results = {}
    print("| set | faces | bones | method | ARI | coverage | purity | segments | seconds |")
    print("|---|---|---|---|---|---|---|---|---|")
    for folder in args.sets:
        name = os.path.basename(os.path.normpath(folder))
        with tempfile.TemporaryDirectory() as work:
            r = one_set(folder, work, args.dembones_python)
        # Keyed by the folder as given: sets of one character from several seeds share a name.
        results[os.path.normpath(folder)] = r
        for method, m in r["rows"].items():
            print(f"| {name} | {r['faces']:,} | {r['bones']} | {method} | {m['ari']:.3f} | "
                  f"{m['coverage']:.3f} | {m['purity']:.3f} | {m['segments']} | {m['seconds']:.2f} |",
                  flush=True)
    with open(args.json, "w") as f:
        json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
