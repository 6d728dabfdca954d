#!/usr/bin/env python3
"""Dem Bones (SSDR skinning decomposition, Le & Deng 2012) as a segmentation peer.

Fits `--bones` bones to the poses, then labels each vertex with its largest skin weight, as the
ground truth of ../shared/data/gt is made. Needs `pip install py-dem-bones==0.13.1 numpy`
(scripts/requirements-peers.txt); kept out of the test suite's venv.

    python3 scripts/peers/dembones.py REST.obj POSE.obj... --bones N -o labels.txt

Writes one integer per vertex (text; `rigidseg eval OUT --truth T --predicted labels.txt` scores
it) and prints a JSON line with the seconds the solve took.
"""
import argparse
import json
import sys
import time

import numpy as np


def read_obj(path, with_faces):
    verts, faces = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
            elif with_faces and line.startswith("f "):
                faces.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    return np.asarray(verts, dtype=np.float64), faces


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rest")
    ap.add_argument("poses", nargs="+")
    ap.add_argument("--bones", type=int, required=True)
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("-o", "--output", required=True)
    args = ap.parse_args()
    try:
        import py_dem_bones
    except ImportError:
        sys.exit("dembones.py: needs py-dem-bones: pip install -r scripts/requirements-peers.txt")
    rest, faces = read_obj(args.rest, True)
    poses = np.stack([read_obj(p, False)[0] for p in args.poses])
    if poses.shape[1:] != rest.shape:
        sys.exit(f"dembones.py: poses have {poses.shape[1]} vertices, {args.rest} has {len(rest)}")
    start = time.perf_counter()
    result = py_dem_bones.solve_skinning(
        rest, poses, args.bones, faces=faces, max_influences=4, iterations=args.iterations
    )
    seconds = time.perf_counter() - start
    labels = np.argmax(np.asarray(result.weights), axis=0)
    np.savetxt(args.output, labels, fmt="%d")
    print(json.dumps({"seconds": seconds, "bones": int(np.asarray(result.weights).shape[0]),
                      "segments": int(len(np.unique(labels)))}))


if __name__ == "__main__":
    main()
