#!/usr/bin/env python3
"""A hard-surface robot as a ground-truth set: the biped's bone table (make_skinned_characters.py)
with one closed cylinder per bone and two plates bolted onto each, every piece a separate mesh
(no shared edge with anything) weighted 1.0 to its bone, as mechanical rigs are. The same seeded
random poses as the skinned characters.

    PY=python-with-bpy   # pip install bpy==4.5.4 (Python 3.11); not used by CI
    $PY scripts/make_robot.py SEED OUTDIR

Writes OUTDIR/robot-biped/{rest.obj,poses/NNN.obj,gt_vertex_labels.txt,joints.txt}.
"""
import math
import os
import random
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_skinned_characters as m  # noqa: E402 (sets up bpy)
import bmesh  # noqa: E402
import bpy  # noqa: E402
from mathutils import Matrix, Vector  # noqa: E402


def piece(bm, centre, axis, length, radius, sides):
    """A closed cylinder along `axis` (unit) centred at `centre`, into `bm`."""
    rot = Vector((0, 0, 1)).rotation_difference(axis).to_matrix().to_4x4()
    mat = Matrix.Translation(centre) @ rot
    bmesh.ops.create_cone(bm, cap_ends=True, cap_tris=False, segments=sides, radius1=radius,
                          radius2=radius, depth=length, matrix=mat)


def build(ch, rng):
    names = [b[0] for b in ch["bones"]]
    rig = m.build_armature(ch)
    me = bpy.data.meshes.new("robot")
    obj = bpy.data.objects.new("robot", me)
    bpy.context.scene.collection.objects.link(obj)
    bm = bmesh.new()
    owner = []
    for i, (name, h, t, _p, r0, r1, _s, _k) in enumerate(ch["bones"]):
        h, t = Vector(h), Vector(t)
        axis = (t - h).normalized()
        length = (t - h).length
        radius = 0.8 * max(min(r0, r1), 0.008)
        before = len(bm.verts)
        # the link, shortened at both ends so neighbouring links do not touch
        piece(bm, (h + t) / 2, axis, 0.8 * length, radius, 12)
        # two plates on its surface, at random places along it
        side = axis.orthogonal().normalized()
        for _ in range(2):
            turn = Matrix.Rotation(rng.uniform(0, 2 * math.pi), 3, axis)
            normal = turn @ side
            at = h + axis * length * rng.uniform(0.3, 0.7) + normal * radius
            piece(bm, at, normal, 0.15 * radius, 0.3 * radius, 6)
        owner += [i] * (len(bm.verts) - before)
    bmesh.ops.triangulate(bm, faces=bm.faces)
    bm.to_mesh(me)
    bm.free()
    for name in names:
        obj.vertex_groups.new(name=name)
    for v, i in enumerate(owner):
        obj.vertex_groups[names[i]].add([v], 1.0, "REPLACE")
    mod = obj.modifiers.new("rig", "ARMATURE")
    mod.object = rig
    return rig, obj, owner


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    seed, out = int(sys.argv[1]), sys.argv[2]
    m.reset()
    ch = m.biped()
    ch["name"] = "robot-biped"
    rng = random.Random(seed)
    rig, obj, owner = build(ch, rng)
    folder = os.path.join(out, ch["name"])
    os.makedirs(os.path.join(folder, "poses"), exist_ok=True)
    faces = [tuple(p.vertices) for p in obj.data.polygons]
    rig.data.pose_position = "REST"
    bpy.context.view_layer.update()
    m.write_obj(os.path.join(folder, "rest.obj"), m.world_coords(obj), faces,
                f"{ch['name']}: bind pose (make_robot.py)")
    rig.data.pose_position = "POSE"
    for k in range(14):
        m.pose(rig, ch, rng, 0.15 if k == 0 else 1.0)
        m.write_obj(os.path.join(folder, "poses", f"{k:03d}.obj"), m.world_coords(obj), faces,
                    f"{ch['name']}: pose {k} (make_robot.py, seed {seed})")
    with open(os.path.join(folder, "gt_vertex_labels.txt"), "w") as f:
        f.write("".join(f"{i}\n" for i in owner))
    with open(os.path.join(folder, "joints.txt"), "w") as f:
        f.write("".join(f"{i} {b[0]}\n" for i, b in enumerate(ch["bones"])))
    print(f"{folder}: {len(owner)} vertices, {len(faces)} triangles, {len(ch['bones'])} bones, "
          f"{3 * len(ch['bones'])} separate pieces")


if __name__ == "__main__":
    main()
