#!/usr/bin/env python3
"""Weld a quality set: vertices that coincide in the rest pose and in every pose become one
(the first copy's place and truth label), as ../shared/data/gt/khronos-fox-survey was welded
from the glTF's flat-shaded corners. A peer that follows the mesh's edges (Dem Bones floods
its clusters along them) needs this: on the Fox unwelded (1,728 vertices, no shared edge) it
scores ARI 0.007; rigidseg welds by itself and gives the same parts either way.

    python3 scripts/weld_set.py SET OUT     # SET as scripts/asset_to_set.py writes it
"""
import glob
import os
import shutil
import sys

import numpy as np


def read_obj(path):
    points, faces = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                points.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                faces.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    return np.array(points), faces


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    src, dst = sys.argv[1:]
    rest, faces = read_obj(os.path.join(src, "rest.obj"))
    poses = sorted(glob.glob(os.path.join(src, "poses", "*.obj")))
    frames = [read_obj(p)[0] for p in poses]
    if any(f.shape != rest.shape for f in frames):
        sys.exit(f"weld_set.py: {src}: a pose has another vertex count than rest.obj")
    # Copies agree to the digits the set was written with.
    trajectory = np.concatenate([rest] + frames, axis=1).round(6)
    _, first, copy_of = np.unique(trajectory, axis=0, return_index=True, return_inverse=True)
    copy_of = copy_of.ravel()
    order = np.argsort(first)  # welded vertices in the order of their first copy
    welded_of_unique = np.empty_like(order)
    welded_of_unique[order] = np.arange(len(order))
    welded = welded_of_unique[copy_of]
    kept = first[order]
    with open(os.path.join(src, "gt_vertex_labels.txt")) as f:
        labels = f.read().split()
    if len(labels) != len(rest):
        sys.exit(f"weld_set.py: {src}: gt_vertex_labels.txt has {len(labels)} labels for "
                 f"{len(rest)} vertices")
    os.makedirs(os.path.join(dst, "poses"), exist_ok=True)

    def write(path, points):
        with open(path, "w") as f:
            f.write("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in points[kept]))
            f.write("".join("f " + " ".join(str(welded[i] + 1) for i in face) + "\n"
                            for face in faces))

    write(os.path.join(dst, "rest.obj"), rest)
    for path, points in zip(poses, frames):
        write(os.path.join(dst, "poses", os.path.basename(path)), points)
    with open(os.path.join(dst, "gt_vertex_labels.txt"), "w") as f:
        f.write("".join(f"{labels[i]}\n" for i in kept))
    for name in ("joints.txt", "bone_parents.txt"):  # per bone, not per vertex: as they are
        if os.path.exists(os.path.join(src, name)):
            shutil.copyfile(os.path.join(src, name), os.path.join(dst, name))
    print(f"{dst}: {len(kept)} of {len(rest)} vertices")


if __name__ == "__main__":
    main()
