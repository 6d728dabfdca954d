#!/usr/bin/env python3
"""Loop-subdivide a set of poses that share one triangle connectivity (numpy only).

    python scripts/loop_subdivide.py --levels 2 -o OUTDIR cat-reference.obj cat-0*.obj

Every input OBJ must have the same vertex count and faces (the first file's faces are used).
Each level splits every triangle into four; positions follow Loop's rules (Warren's weights
for even vertices, 1/8-3/8 for odd ones, the 1/8-3/4 crease rule on boundaries), applied to
every pose with the same weights, so the outputs keep one shared connectivity.
"""
import argparse
import os
import sys

import numpy as np


def read_obj(path, want_faces):
    verts, faces = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                verts.append(line.split()[1:4])
            elif want_faces and line.startswith("f "):
                idx = [int(t.split("/")[0]) for t in line.split()[1:]]
                if len(idx) != 3:
                    sys.exit(f"{path}: Loop subdivision needs triangles; found a face with {len(idx)} corners")
                faces.append(idx)
    v = np.asarray(verts, dtype=np.float64)
    if not want_faces:
        return v, None
    fa = np.asarray(faces, dtype=np.int64)
    fa = np.where(fa > 0, fa - 1, len(v) + fa)
    return v, fa


def subdivide_once(faces, n):
    """Returns (new faces, function mapping old positions to new ones)."""
    corners = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1)  # (m, 3, 2)
    opposite = faces[:, [2, 0, 1]]  # vertex opposite each face edge
    lo = corners.min(axis=2).ravel()
    hi = corners.max(axis=2).ravel()
    keys = lo * n + hi
    uniq, edge_of = np.unique(keys, return_inverse=True)
    edge_of = edge_of.reshape(-1, 3)
    e_lo, e_hi = uniq // n, uniq % n
    e_count = np.bincount(edge_of.ravel(), minlength=len(uniq))
    boundary = e_count == 1
    opp_sum_idx = opposite.ravel()

    # Valence and neighbour sums from unique edges; boundary neighbours separately.
    valence = np.bincount(e_lo, minlength=n) + np.bincount(e_hi, minlength=n)
    on_boundary = np.zeros(n, dtype=bool)
    on_boundary[e_lo[boundary]] = True
    on_boundary[e_hi[boundary]] = True
    k = np.maximum(valence, 1).astype(np.float64)
    beta = (5.0 / 8.0 - (3.0 / 8.0 + 0.25 * np.cos(2.0 * np.pi / k)) ** 2) / k

    m = len(faces)
    new_faces = np.empty((4 * m, 3), dtype=np.int64)
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    ab, bc, ca = n + edge_of[:, 0], n + edge_of[:, 1], n + edge_of[:, 2]
    new_faces[0::4] = np.stack([a, ab, ca], axis=1)
    new_faces[1::4] = np.stack([ab, b, bc], axis=1)
    new_faces[2::4] = np.stack([ca, bc, c], axis=1)
    new_faces[3::4] = np.stack([ab, bc, ca], axis=1)

    def apply(p):
        d = p.shape[1]
        nb_sum = np.zeros((n, d))
        np.add.at(nb_sum, e_lo, p[e_hi])
        np.add.at(nb_sum, e_hi, p[e_lo])
        bnd_sum = np.zeros((n, d))
        np.add.at(bnd_sum, e_lo[boundary], p[e_hi[boundary]])
        np.add.at(bnd_sum, e_hi[boundary], p[e_lo[boundary]])
        even = (1.0 - valence * beta)[:, None] * p + beta[:, None] * nb_sum
        even[on_boundary] = 0.75 * p[on_boundary] + 0.125 * bnd_sum[on_boundary]
        opp = np.zeros((len(uniq), d))
        np.add.at(opp, edge_of.ravel(), p[opp_sum_idx])
        odd = 0.375 * (p[e_lo] + p[e_hi]) + 0.125 * opp
        odd[boundary] = 0.5 * (p[e_lo[boundary]] + p[e_hi[boundary]])
        return np.concatenate([even, odd])

    return new_faces, apply


def write_obj(path, v, faces, note):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(f"# {note}\n")
        np.savetxt(f, v, fmt="v %.7g %.7g %.7g")
        np.savetxt(f, faces + 1, fmt="f %d %d %d")
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("poses", nargs="+")
    ap.add_argument("-o", "--output", required=True, help="output directory")
    ap.add_argument("--levels", type=int, default=1)
    args = ap.parse_args()
    os.makedirs(args.output, exist_ok=True)
    v0, faces = read_obj(args.poses[0], True)
    n = len(v0)
    steps = []
    for _ in range(args.levels):
        faces_next, apply = subdivide_once(faces, n)
        steps.append(apply)
        n = n + len(np.unique(np.sort(np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], 1), axis=2).reshape(-1, 2), axis=0))
        faces = faces_next
    for path in args.poses:
        v, _ = read_obj(path, False)
        if len(v) != len(v0):
            sys.exit(f"{path}: has {len(v)} vertices but {args.poses[0]} has {len(v0)}")
        for apply in steps:
            v = apply(v)
        out = os.path.join(args.output, os.path.basename(path))
        write_obj(out, v, faces, f"Loop-subdivided x{4 ** args.levels} from {os.path.basename(path)}")
    print(f"{len(args.poses)} poses, {len(faces)} triangles, {n} vertices -> {args.output}")


if __name__ == "__main__":
    main()
