#!/usr/bin/env python3
"""Independent check of rigidseg's numbers: t1, t2, d1, d2 from OBJ poses, in numpy (float64).

    python scripts/crosscheck.py OUTDIR pose.obj...   # OUTDIR: a rigidseg segment run on the same poses

Recomputes the method from scratch — dual graph, signed dihedral angles by atan2, max - min,
Kruskal, t1 = ln 4 * mean, Gaussian t2, the small-segment merge — and compares with
OUTDIR/report.json and OUTDIR/face_labels.npy. Exits non-zero on disagreement.
"""
import json
import os
import sys

import numpy as np

NOISE_FLOOR = 1e-4


def read_obj(path, faces_too):
    v, f = [], []
    for line in open(path):
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:4]])
        elif faces_too and line.startswith("f "):
            f.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    return np.array(v, dtype=np.float32).astype(np.float64), f


def dual_arcs(faces):
    sides = {}
    for fi, face in enumerate(faces):
        for i in range(len(face)):
            a, b = face[i], face[(i + 1) % len(face)]
            sides.setdefault((min(a, b), max(a, b)), []).append((fi, a, b))
    arcs = []
    for key in sorted(sides):
        group = sides[key]
        # More than 8 faces on an edge: each joined to the next, not to every other (as rigidseg).
        crowded = len(group) > 8
        for i in range(len(group)):
            for j in range(i + 1, min(i + 2, len(group)) if crowded else len(group)):
                (f0, a0, b0), (f1, a1, b1) = group[i], group[j]
                arcs.append((f0, f1, a0, b0, a0 == a1))
    return arcs


def normals(v, faces):
    out = np.zeros((len(faces), 3))
    for i, face in enumerate(faces):
        p = v[face] - v[face[0]]
        out[i] = np.cross(p[1:-1], p[2:]).sum(axis=0)
    return out


class DSU:
    def __init__(self, n):
        self.p = list(range(n))
        self.s = [1] * n

    def find(self, x):
        while self.p[x] != x:
            self.p[x] = self.p[self.p[x]]
            x = self.p[x]
        return x

    def union(self, a, b):
        a, b = self.find(a), self.find(b)
        if a == b:
            return False
        if self.s[a] < self.s[b]:
            a, b = b, a
        self.p[b] = a
        self.s[a] += self.s[b]
        return True


def main():
    outdir, poses = sys.argv[1], sys.argv[2:]
    v0, faces = read_obj(poses[0], True)
    arcs = dual_arcs(faces)
    f0 = np.array([a[0] for a in arcs]); f1 = np.array([a[1] for a in arcs])
    ea = np.array([a[2] for a in arcs]); eb = np.array([a[3] for a in arcs])
    flip = np.where([a[4] for a in arcs], -1.0, 1.0)
    lo = np.full(len(arcs), np.inf); hi = np.full(len(arcs), -np.inf)
    for path in poses:
        v, _ = read_obj(path, False)
        n = normals(v, faces)
        n0, n1 = n[f0], n[f1] * flip[:, None]
        e = v[eb] - v[ea]
        e /= np.linalg.norm(e, axis=1)[:, None]
        ang = np.arctan2(np.einsum("ij,ij->i", np.cross(n0, n1), e), np.einsum("ij,ij->i", n0, n1))
        ok = (np.linalg.norm(n0, axis=1) > 0) & (np.linalg.norm(n1, axis=1) > 0)
        lo = np.where(ok, np.minimum(lo, ang), lo); hi = np.where(ok, np.maximum(hi, ang), hi)
    w = np.where(lo <= hi, hi - lo, 0.0)
    w[w < NOISE_FLOOR] = 0.0
    order = np.lexsort((np.arange(len(arcs)), w))
    dsu, tree = DSU(len(faces)), []
    for i in order:
        if dsu.union(f0[i], f1[i]):
            tree.append(i)
    tw = w[tree]
    t1 = np.log(4) * tw.mean()
    dsu = DSU(len(faces))
    for i in tree:
        if w[i] <= t1:
            dsu.union(f0[i], f1[i])
    roots = [dsu.find(x) for x in range(len(faces))]
    d1 = len(set(roots))
    sizes = np.array([dsu.s[r] for r in set(roots)], dtype=np.float64)
    t2 = 1 + 3 * np.sqrt(np.mean((sizes - 1) ** 2))
    for i in tree:
        if w[i] > t1:
            if dsu.s[dsu.find(f0[i])] < t2 or dsu.s[dsu.find(f1[i])] < t2:
                dsu.union(f0[i], f1[i])
    labels = [dsu.find(x) for x in range(len(faces))]
    d2 = len(set(labels))
    report = json.load(open(os.path.join(outdir, "report.json")))
    ours = np.load(os.path.join(outdir, "face_labels.npy"))
    pairs = set(zip(labels, ours.tolist()))
    same = len(pairs) == d2 == len(set(ours.tolist()))
    print(f"{'':10} {'numpy':>14} {'rigidseg':>14}")
    for name, a in [("t1", t1), ("t2", t2), ("d1", d1), ("d2", d2)]:
        print(f"{name:10} {a:14.6f} {report[name]:14.6f}")
    print(f"same face partition: {same}")
    ok = abs(t1 - report["t1"]) < 1e-4 * max(t1, 1e-9) and abs(t2 - report["t2"]) < 1e-3 * t2 and d2 == report["d2"]
    sys.exit(0 if ok and same else 1)


if __name__ == "__main__":
    main()
