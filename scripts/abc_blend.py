"""Writes an N-frame Alembic (Ogawa) cache with Blender's exporter: OBJ poses blended in order
(the same smoothstep walk as `bench_tools blend` writes to PC2), for the Alembic rows of
scripts/bench.sh. Needs bpy (pip install bpy==4.5.4 with Python 3.11; large, so not in CI):

    /work/venvs/bpy/bin/python scripts/abc_blend.py --frames N -o OUT.abc REST.obj POSE.obj...
"""
import argparse
import sys

import bpy


def read_obj(path):
    v, f = [], []
    for line in open(path):
        if line.startswith("v "):
            v.append(tuple(map(float, line.split()[1:4])))
        elif line.startswith("f "):
            f.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    return v, f


def weights(t, frames, shapes):
    """(i, j, s): frame t blends pose i into pose j by smoothstep s."""
    u = 0.0 if frames == 1 else t * (shapes - 1) / (frames - 1)
    i = min(int(u), shapes - 1)
    j = min(i + 1, shapes - 1)
    s = u - i
    return i, j, s * s * (3 - 2 * s)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, required=True)
    ap.add_argument("-o", required=True)
    ap.add_argument("poses", nargs="+")
    a = ap.parse_args(argv)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    v0, f0 = read_obj(a.poses[0])
    me = bpy.data.meshes.new("cat")
    me.from_pydata(v0, [], f0)
    ob = bpy.data.objects.new("cat", me)
    bpy.context.scene.collection.objects.link(ob)
    ob.shape_key_add(name="Basis")
    for k, p in enumerate(a.poses[1:]):
        kb = ob.shape_key_add(name=f"pose{k + 1}")
        v, _ = read_obj(p)
        kb.data.foreach_set("co", [c for xyz in v for c in xyz])
    keys = me.shape_keys
    n = len(a.poses)
    value = [[0.0] * a.frames for _ in range(n)]
    for t in range(a.frames):
        i, j, s = weights(t, a.frames, n)
        value[i][t] += 1 - s
        value[j][t] += s
    # One keyframe_insert per key makes the action (and its slot); the rest are bulk-set.
    for k in range(1, n):
        kb = keys.key_blocks[f"pose{k}"]
        kb.value = value[k][0]
        kb.keyframe_insert("value", frame=1)
    action = keys.animation_data.action
    for k in range(1, n):
        fc = action.fcurves.find(f'key_blocks["pose{k}"].value')
        fc.keyframe_points.add(a.frames - 1)
        fc.keyframe_points.foreach_set("co", [c for t in range(a.frames) for c in (t + 1, value[k][t])])
        fc.keyframe_points.foreach_set("interpolation", [1] * a.frames)  # LINEAR
        fc.update()
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, a.frames
    bpy.ops.wm.alembic_export(filepath=a.o, start=1, end=a.frames, selected=False, face_sets=False,
                              uvs=False, normals=False, vcolors=False, orcos=False, apply_subdiv=False,
                              triangulate=False, export_hair=False, export_particles=False,
                              export_custom_properties=False, evaluation_mode="RENDER")
    print(f"{a.o}: {a.frames} frames of {len(v0)} points")


if __name__ == "__main__":
    main()
