#!/usr/bin/env python3
"""Pose sets that real exports produce and that once cost rigidseg quadratic time or wrong parts
(README, Reliability); plain Python, no packages.

    python3 scripts/adversarial.py stacked N OUT       # N copies of one triangle on a strip
    python3 scripts/adversarial.py fan N OUT           # N triangles around one pole vertex
    python3 scripts/adversarial.py far D OUT POSES...  # POSES plus a 0.01-unit triangle D away
    python3 scripts/adversarial.py loose D OUT POSES...  # POSES plus one vertex no face uses
    python3 scripts/adversarial.py scale S OUT POSES...  # POSES with every coordinate times S

Each writes OUT/pose-NN.obj (three poses for the generated ones); segment with
`rigidseg segment OUT/pose-*.obj -o RUN`.
"""
import math
import os
import sys


def write(out, poses, faces):
    os.makedirs(out, exist_ok=True)
    for k, verts in enumerate(poses):
        with open(os.path.join(out, f"pose-{k:02}.obj"), "w") as f:
            f.writelines(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in verts)
            f.writelines("f " + " ".join(str(v + 1) for v in face) + "\n" for face in faces)


def read(path):
    verts, faces = [], []
    for line in open(path):
        t = line.split()
        if t and t[0] == "v":
            verts.append(tuple(float(x) for x in t[1:4]))
        elif t and t[0] == "f":
            faces.append([int(c.split("/")[0]) - 1 for c in t[1:]])
    return verts, faces


def strip(bend):
    # 20 quads along x as triangle pairs, curling about y from the middle on (`bend` radians per
    # unit of length)
    verts = []
    for i in range(21):
        x = i * 0.1
        a = bend * max(0.0, x - 1.0)
        px, pz = (x, 0.0) if x <= 1.0 else (1.0 + (x - 1.0) * math.cos(a), -(x - 1.0) * math.sin(a))
        verts += [(px, 0.0, pz), (px, 0.1, pz)]
    faces = [f for i in range(20) for f in ([2 * i, 2 * i + 2, 2 * i + 1], [2 * i + 1, 2 * i + 2, 2 * i + 3])]
    return verts, faces


def main():
    kind, arg, out, inputs = sys.argv[1], float(sys.argv[2]), sys.argv[3], sys.argv[4:]
    if kind == "stacked":
        poses, faces = [], None
        for k in range(3):
            verts, faces = strip(0.4 * k)
            poses.append(verts)
        write(out, poses, faces + [faces[5]] * int(arg))
    elif kind == "fan":
        n = int(arg)
        poses = [[(0.0, 0.0, 0.3 * k)] + [(math.cos(2 * math.pi * i / n), math.sin(2 * math.pi * i / n),
                                           0.3 * k * (i % 2)) for i in range(n)] for k in range(3)]
        write(out, poses, [[0, 1 + i, 1 + (i + 1) % n] for i in range(n)])
    else:
        poses, faces = [], None
        for path in inputs:
            verts, faces = read(path)
            poses.append(verts)
        n = len(poses[0])
        if kind == "far":
            poses = [v + [(arg, 0, 0), (arg + 0.01, 0, 0), (arg, 0.01, 0)] for v in poses]
            faces = faces + [[n, n + 1, n + 2]]
        elif kind == "loose":
            poses = [v + [(arg, 0, 0)] for v in poses]
        elif kind == "scale":
            poses = [[(x * arg, y * arg, z * arg) for x, y, z in v] for v in poses]
        else:
            sys.exit(f"adversarial.py: unknown kind {kind!r} (stacked, fan, far, loose, scale)")
        write(out, poses, faces)


if __name__ == "__main__":
    main()
