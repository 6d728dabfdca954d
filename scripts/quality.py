#!/usr/bin/env python3
"""The quality table: the paper's method, the default method and Dem Bones on sets with truth.

A set is a folder with rest.obj, poses/*.obj and gt_vertex_labels.txt (as ../shared/data/gt/*).
Every row is scored by `rigidseg eval --on vertex` against the truth; Dem Bones is given the
truth's bone count (the labels it uses). Prints a Markdown table and writes quality.json, then
where the issue's target holds (ARI at least Dem Bones', coverage and purity within 0.02).
`--peers OLD.json` takes Dem Bones' rows from an earlier run instead of running it again, so
trying a rule on every set costs only rigidseg's own runs.

    python3 scripts/quality.py ../shared/data/gt/* [--dembones-python .venv-peers/bin/python]
    python3 scripts/quality.py SETS... --peers quality.json --json try.json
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
    ap.add_argument("--peers", help="quality.json of an earlier run: its Dem Bones rows, not a new run")
    args = ap.parse_args()
    peers = {}
    if args.peers:
        with open(args.peers) as f:
            peers = json.load(f)
    if not os.access(EXE, os.X_OK):
        sys.exit("quality.py: build first: cargo build --release")
    results = {}
    print("| set | faces | bones | method | ARI | coverage | purity | segments | seconds |")
    print("|---|---|---|---|---|---|---|---|---|")
    for folder in args.sets:
        name = os.path.basename(os.path.normpath(folder))
        with tempfile.TemporaryDirectory() as work:
            r = one_set(folder, work, None if args.peers else args.dembones_python)
        key = os.path.normpath(folder)
        for method, m in peers.get(key, {}).get("rows", {}).items():
            if method.startswith("Dem Bones"):
                r["rows"][method] = m
        # Keyed by the folder as given: sets of one character from several seeds share a name.
        results[key] = r
        for method, m in r["rows"].items():
            print(f"| {name} | {r['faces']:,} | {r['bones']} | {method} | {m['ari']:.3f} | "
                  f"{m['coverage']:.3f} | {m['purity']:.3f} | {m['segments']} | {m['seconds']:.2f} |",
                  flush=True)
    with open(args.json, "w") as f:
        json.dump(results, f, indent=1)
    print_target(results)


def print_target(results):
    """Where the target holds against Dem Bones given N, at N and at the automatic count."""
    def holds(m, d):
        return (m["ari"] >= d["ari"] and m["coverage"] >= d["coverage"] - 0.02
                and m["purity"] >= d["purity"] - 0.02)
    counted, at_n, auto, misses = 0, 0, 0, []
    for key, r in results.items():
        rows = r["rows"]
        peer = next((m for k, m in rows.items() if k.startswith("Dem Bones")), None)
        if peer is None:
            continue
        counted += 1
        a = holds(rows["default"], peer)
        n = f"default at {r['bones']}" in rows and holds(rows[f"default at {r['bones']}"], peer)
        auto, at_n = auto + a, at_n + n
        if not (a and n):
            misses.append(f"{key} ({'' if a else 'automatic '}{'' if n else 'at N'})".replace(" )", ")"))
    if counted:
        print(f"\ntarget holds on {at_n} of {counted} sets at N, {auto} at the automatic count")
        for m in misses:
            print(f"  not: {m}")


if __name__ == "__main__":
    main()
