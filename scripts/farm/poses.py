#!/usr/bin/env python3
"""Writes a small articulated animation as OBJ files for the farm engine tests.

A tube of three rigid links along x bends at two joints (skinned smoothly across each joint)
over FRAMES frames: rest.obj plus pose-0001.obj ... in OUTDIR.

    poses.py OUTDIR [FRAMES]
"""
import sys
from pathlib import Path

import numpy as np


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def tube(rings=37, sides=12, length=3.0, radius=0.2):
    rng = np.random.default_rng(7)  # jitter breaks ties between symmetric arcs
    x = np.repeat(np.linspace(0, length, rings), sides)
    phi = np.tile(np.linspace(0, 2 * np.pi, sides, endpoint=False), rings)
    points = np.stack([x, radius * np.cos(phi), radius * np.sin(phi)], 1)
    points += rng.uniform(-0.002, 0.002, points.shape)
    faces = []
    for r in range(rings - 1):
        for s in range(sides):
            a, b = r * sides + s, r * sides + (s + 1) % sides
            c, d = a + sides, b + sides
            faces += [(a, c, d), (a, d, b)]
    return points, np.array(faces)


def pose(rest, t, frames):
    phase = 2 * np.pi * t / frames
    out = rest.copy()
    transform = (np.eye(3), np.zeros(3))
    for j, joint_x in enumerate([1.0, 2.0]):
        r = rotation([0, 0.3 * j, 1], 0.6 * np.sin(phase + 1.3 * j))
        joint = np.array([joint_x, 0, 0])
        # Compose with the transform of the links before this joint.
        rot, shift = transform
        rot, shift = rot @ r, rot @ (joint - r @ joint) + shift
        w = np.clip((rest[:, 0] - (joint_x - 0.1)) / 0.2, 0, 1)[:, None]
        moved = rest @ rot.T + shift
        out = out * (1 - w) + moved * w
        transform = (rot, shift)
    return out


def write_obj(path, points, faces):
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in points]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    Path(path).write_text("\n".join(lines) + "\n")


def main():
    out = Path(sys.argv[1])
    frames = int(sys.argv[2]) if len(sys.argv) > 2 else 24
    out.mkdir(parents=True, exist_ok=True)
    rest, faces = tube()
    write_obj(out / "rest.obj", rest, faces)
    for t in range(frames):
        write_obj(out / f"pose-{t + 1:04d}.obj", pose(rest, t, frames), faces)


if __name__ == "__main__":
    main()
