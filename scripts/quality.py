#!/usr/bin/env python3
"""The quality table: the paper's method, the default method and Dem Bones on sets with truth.

A set is a folder with rest.obj, poses/*.obj and gt_vertex_labels.txt (as ../shared/data/gt/*).
Every row is scored by `rigidseg eval --on vertex` against the truth; Dem Bones is given the
truth's bone count (the labels it uses). The face ARI column scores the face labels (what a
face-based consumer reads; Dem Bones' are its vertex labels' majority per face) by `rigidseg
eval --on face` against the truth's faces, each the label most of its corners hold. Prints a Markdown table and writes quality.json, then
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


def faces_of(rest):
    return [[int(t.split("/")[0]) - 1 for t in line.split()[1:]]
            for line in open(rest) if line.startswith("f ")]


def face_majority(faces, labels):
    """Each face's label: the one most of its corners hold (ties: the lowest)."""
    out = []
    for face in faces:
        held = {}
        for v in face:
            held[labels[v]] = held.get(labels[v], 0) + 1
        most = max(held.values())
        out.append(min(l for l, n in held.items() if n == most))
    return out


def write_ints(path, values):
    with open(path, "w") as f:
        f.write("\n".join(str(v) for v in values) + "\n")


def face_ari(outdir, face_truth, predicted=None):
    """ARI of the written faces (or `predicted` face labels) against the truth's faces."""
    cmd = [EXE, "eval", outdir, "--truth", face_truth, "--on", "face", "--json"]
    if predicted:
        cmd += ["--predicted", predicted]
    return json.loads(run(cmd)[1])["ari"]


def one_set(folder, work, dembones_python):
    rest = os.path.join(folder, "rest.obj")
    poses = sorted(glob.glob(os.path.join(folder, "poses", "*.obj")))
    truth = os.path.join(folder, "gt_vertex_labels.txt")
    vertex_truth = [int(x) for x in open(truth).read().split()]
    bones = len({x for x in vertex_truth if x >= 0})
    faces = faces_of(rest)
    # The truth's faces, for the face labels a face-based consumer reads.
    face_truth = os.path.join(work, "face_truth.txt")
    write_ints(face_truth, face_majority(faces, vertex_truth))
    rows = {}
    for name, flags in [("paper", ["--method", "paper"]), ("default", [])]:
        out = os.path.join(work, name)
        secs, _ = run([EXE, "segment", rest, *poses, "-o", out, "-q", *flags])
        rows[name] = dict(score(out, truth), face_ari=face_ari(out, face_truth), seconds=secs)
        at = out + f"-at-{bones}"
        try:
            secs2, _ = run([EXE, "relabel", out, "--segments", str(bones), "-o", at])
        except subprocess.CalledProcessError as e:
            # A mesh of more separate pieces than bones: the paper's method cannot go that low.
            print(f"quality.py: {folder}: {name} at {bones}: {e.stderr.strip()}", file=sys.stderr)
            continue
        rows[f"{name} at {bones}"] = dict(score(at, truth), face_ari=face_ari(at, face_truth),
                                          seconds=secs + secs2)
    if dembones_python:
        labels = os.path.join(work, "dembones.txt")
        secs, _ = run([dembones_python, os.path.join(ROOT, "scripts", "peers", "dembones.py"),
                       rest, *poses, "--bones", str(bones), "-o", labels])
        # Dem Bones labels vertices; its faces are their corners' majority.
        db_faces = os.path.join(work, "dembones_faces.txt")
        write_ints(db_faces, face_majority(faces, [int(x) for x in open(labels).read().split()]))
        rows[f"Dem Bones ({bones} bones)"] = dict(
            score(os.path.join(work, "paper"), truth, labels),
            face_ari=face_ari(os.path.join(work, "paper"), face_truth, db_faces), seconds=secs)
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
    # A glob over a data folder also matches its README: anything that is not a set is named
    # and left out; a folder without the files of a set is an error.
    sets = []
    for folder in args.sets:
        if not os.path.isdir(folder):
            print(f"quality.py: skipped {folder}: not a folder", file=sys.stderr)
            continue
        missing = [f for f in ("rest.obj", "gt_vertex_labels.txt", "poses")
                   if not os.path.exists(os.path.join(folder, f))]
        if missing:
            sys.exit(f"quality.py: {folder}: not a set (no {', '.join(missing)}); "
                     "a set holds rest.obj, poses/*.obj and gt_vertex_labels.txt")
        sets.append(folder)
    results = {}
    print("| set | faces | bones | method | ARI | coverage | purity | segments | face ARI | seconds |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for folder in sets:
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
            face = f"{m['face_ari']:.3f}" if m.get("face_ari") is not None else "–"
            print(f"| {name} | {r['faces']:,} | {r['bones']} | {method} | {m['ari']:.3f} | "
                  f"{m['coverage']:.3f} | {m['purity']:.3f} | {m['segments']} | {face} | "
                  f"{m['seconds']:.2f} |", flush=True)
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
    means = []
    for row in ("default", "paper", "Dem Bones"):
        faces = [m["face_ari"] for r in results.values() for k, m in r["rows"].items()
                 if (k == row or (row == "Dem Bones" and k.startswith(row)))
                 and m.get("face_ari") is not None]
        if faces:
            means.append(f"{row} {sum(faces) / len(faces):.3f} ({len(faces)} sets)")
    if means:
        print("face labels, mean ARI against the truth's faces: " + ", ".join(means))


if __name__ == "__main__":
    main()
