#!/usr/bin/env python3
"""Crack a set of poses into one piece per face (numpy only): every face gets its own copies of
its corners, pulled a share toward the face's centre, so no two faces share an edge or a
vertex, as a cracked or exploded export is.

    python scripts/crack_mesh.py [--pull 0.01] -o OUTDIR cat-reference.obj cat-0*.obj

Every input OBJ must have the same vertex count and faces (the first file's faces are used);
the outputs keep the face order, so face labels compare with the uncracked mesh's.
"""
import argparse
import os

import numpy as np


def read_obj(path, faces):
    vs, fs = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                vs.append([float(x) for x in line.split()[1:4]])
            elif faces and line.startswith("f "):
                fs.append([int(x.split("/")[0]) - 1 for x in line.split()[1:]])
    return np.array(vs), fs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pull", type=float, default=0.01, help="share of the way to the centre")
    ap.add_argument("-o", "--out", required=True)
    ap.add_argument("objs", nargs="+")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    _, faces = read_obj(a.objs[0], True)
    starts = np.cumsum([0] + [len(f) for f in faces])
    flat = np.concatenate([np.array(f) for f in faces])
    owner = np.repeat(np.arange(len(faces)), [len(f) for f in faces])
    lines = "".join(f"f {' '.join(str(i + 1) for i in range(s, e))}\n" for s, e in zip(starts[:-1], starts[1:]))
    for path in a.objs:
        v, _ = read_obj(path, False)
        corners = v[flat]
        centre = np.zeros((len(faces), 3))
        np.add.at(centre, owner, corners)
        centre /= np.diff(starts)[:, None]
        corners += a.pull * (centre[owner] - corners)
        with open(os.path.join(a.out, os.path.basename(path)), "w") as f:
            f.write(f"# {os.path.basename(path)} cracked (scripts/crack_mesh.py --pull {a.pull})\n")
            f.write("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in corners))
            f.write(lines)
    print(f"{len(a.objs)} poses, {len(faces)} faces, {len(flat)} vertices -> {a.out}")


if __name__ == "__main__":
    main()
