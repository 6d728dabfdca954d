#!/usr/bin/env python3
"""Writes a long PC2 cache by blending between poses that share one mesh.

    pc2_blend.py POSES_DIR OUT.pc2 FRAMES

Frame t (numbered 1..FRAMES) moves smoothly from pose k to pose k+1 and on around the pose
list, so every frame is a plausible deformation. PC2 layout (3ds Max Point Cache 2, little
endian): "POINTCACHE2\\0", int32 version 1, int32 points, float32 start frame, float32 sample
rate, int32 samples, then float32 xyz per point per sample.
"""
import struct
import sys
from pathlib import Path

import numpy as np


def read_vertices(path):
    rows = [line.split()[1:4] for line in open(path) if line.startswith("v ")]
    return np.asarray(rows, dtype=np.float32)


def main():
    poses_dir, out, frames = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
    poses = [read_vertices(p) for p in sorted(poses_dir.glob("*.obj"))]
    n = len(poses[0])
    per_leg = max(1, frames // len(poses))
    tmp = out.with_name(out.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(b"POINTCACHE2\0" + struct.pack("<iiffi", 1, n, 1.0, 1.0, frames))
        for t in range(frames):
            k, s = divmod(t / per_leg, 1.0)
            a, b = poses[int(k) % len(poses)], poses[(int(k) + 1) % len(poses)]
            w = np.float32(s * s * (3 - 2 * s))
            f.write(((1 - w) * a + w * b).astype("<f4").tobytes())
    tmp.rename(out)


if __name__ == "__main__":
    main()
