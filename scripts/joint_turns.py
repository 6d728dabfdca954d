#!/usr/bin/env python3
"""How far each joint of a ground-truth set turns in its clip, and whether a run's labels split it.

    python3 scripts/joint_turns.py SET OUTDIR [--json] [--core 0.9]

SET is a folder as ../shared/data/gt/* (rest.obj, poses/*.obj, gt_vertex_labels.txt and, when
there, weights_sparse.txt: "vertex bone weight" lines); OUTDIR is what `rigidseg segment` or
`relabel -o` wrote for it (vertex_labels.npy). A joint is a pair of bones whose vertices (by the
truth's labels) share a mesh edge. Each bone's motion is the least-squares rigid fit (Kabsch) of
its core vertices (skin weight at least --core; the bone's 8 heaviest when it has fewer) from the
rest pose to every pose; the joint's turn is the RMS over the poses of the angle between its two
bones' rotations. The joint is "merged" when both bones' vertices are mostly in one segment.

A motion method can only find a joint that moves: this tells a miss the clip cannot show (a joint
turning a degree or two) from one it should have found. Prints a table, turns ascending, and a
summary; --json prints both as JSON.
"""
import argparse
import glob
import json
import os
import sys

import numpy as np

from weld_set import read_obj  # (vertices as an N×3 array, faces 0-based)


def read_weights(path, labels):
    """{bone: {vertex: weight}}: the file's when there, else weight 1 for each vertex's label."""
    weights = {}
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                parts = line.split()
                if len(parts) != 3 or line.startswith("#"):
                    continue
                v, b, w = int(parts[0]), int(parts[1]), float(parts[2])
                weights.setdefault(b, {})[v] = w
    else:
        for v, b in enumerate(labels):
            weights.setdefault(int(b), {})[v] = 1.0
    return weights


def rotation(rest, pose):
    """The rotation of the least-squares rigid fit of `rest` onto `pose` (Kabsch)."""
    h = (rest - rest.mean(0)).T @ (pose - pose.mean(0))
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def angle_degrees(ra, rb):
    c = (np.trace(ra.T @ rb) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def read(path, reader):
    """reader(path), or one line naming the file and the problem, and exit 1."""
    try:
        return reader(path)
    except (OSError, ValueError, IndexError) as e:
        sys.exit(f"joint_turns: {path}: {getattr(e, 'strerror', None) or e}")


def read_names(path):
    """{bone: name} from "index name" lines (none when the file is missing)."""
    names = {}
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                parts = line.split()
                if len(parts) >= 2:
                    names[int(parts[0])] = parts[1]
    return names


def joint_turns(set_dir, labels, core=0.9):
    """The set's joints: dicts with the two bones, the turn (degrees RMS) and whether `labels`
    (a segment per vertex) merge them; joints with a bone of fewer than 3 vertices are left out."""
    at = lambda name: os.path.join(set_dir, name)
    rest, faces = read(at("rest.obj"), read_obj)
    poses = [read(p, read_obj)[0] for p in sorted(glob.glob(at(os.path.join("poses", "*.obj"))))]
    truth = read(at("gt_vertex_labels.txt"), lambda p: np.loadtxt(p, dtype=int).reshape(-1))
    if len(truth) != len(rest) or len(labels) != len(rest):
        sys.exit(f"joint_turns: {set_dir}: {len(rest)} vertices, truth has {len(truth)}, labels {len(labels)}")
    if not poses or any(p.shape != rest.shape for p in poses):
        sys.exit(f"joint_turns: {set_dir}/poses: no poses, or a pose with another vertex count")
    names = read(at("joints.txt"), read_names)
    weights = read(at("weights_sparse.txt"), lambda p: read_weights(p, truth))
    rotations = {}
    for bone, held in weights.items():
        by_weight = sorted(held, key=lambda v: (-held[v], v))
        chosen = [v for v in by_weight if held[v] >= core]
        if len(chosen) < 8:
            chosen = by_weight[:8]
        if len(chosen) >= 3:
            rotations[bone] = [rotation(rest[chosen], p[chosen]) for p in poses]
    pairs = set()
    for face in faces:
        for a, b in zip(face, face[1:] + face[:1]):
            ta, tb = int(truth[a]), int(truth[b])
            if ta != tb:
                pairs.add((min(ta, tb), max(ta, tb)))
    segment_of = {int(b): int(np.bincount(labels[truth == b]).argmax()) for b in np.unique(truth)}
    out = []
    for a, b in sorted(pairs):
        if a not in rotations or b not in rotations:
            continue
        angles = [angle_degrees(ra, rb) for ra, rb in zip(rotations[a], rotations[b])]
        out.append({
            "bones": [names.get(a, str(a)), names.get(b, str(b))],
            "turn_degrees": float(np.sqrt(np.mean(np.square(angles)))),
            "merged": segment_of[a] == segment_of[b],
        })
    out.sort(key=lambda j: (j["turn_degrees"], j["bones"]))
    return out


def summary(joints):
    merged = [j["turn_degrees"] for j in joints if j["merged"]]
    split = [j["turn_degrees"] for j in joints if not j["merged"]]
    return {
        "joints": len(joints),
        "merged": len(merged),
        "merged_under_5_degrees": sum(t < 5 for t in merged),
        "merged_5_to_15_degrees": sum(5 <= t < 15 for t in merged),
        "merged_15_degrees_or_more": sum(t >= 15 for t in merged),
        "least_turn_split": min(split) if split else None,
        "most_turn_merged": max(merged) if merged else None,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("set")
    ap.add_argument("outdir")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--core", type=float, default=0.9,
                    help="skin weight a bone's fitted vertices need (default 0.9)")
    args = ap.parse_args()
    labels_path = os.path.join(args.outdir, "vertex_labels.npy")
    labels = read(labels_path, lambda p: np.load(p).astype(int).reshape(-1))
    joints = joint_turns(args.set, labels, args.core)
    s = summary(joints)
    if args.json:
        print(json.dumps({"joints": joints, "summary": s}, indent=1))
        return
    for j in joints:
        print(f"{j['turn_degrees']:6.1f}°  {j['bones'][0]:24s} {j['bones'][1]:24s} "
              f"{'merged' if j['merged'] else 'split'}")
    print(f"{s['joints']} joints, {s['merged']} merged: {s['merged_under_5_degrees']} turning "
          f"under 5°, {s['merged_5_to_15_degrees']} 5–15°, {s['merged_15_degrees_or_more']} 15° or more")


if __name__ == "__main__":
    main()
