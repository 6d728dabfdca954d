#!/usr/bin/env python3
"""A quality set with truth from any skinned, animated asset Blender imports (glTF/.glb, FBX):
rest.obj (the bind pose), poses/NNN.obj (K frames evenly over one action),
gt_vertex_labels.txt (each vertex's largest skin weight), as in ../shared/data/gt, joints.txt
(bone names) and bone_parents.txt (each bone's parent, -1 for a root; for
scripts/joint_tree_quality.py). Every mesh bound to the armature goes in, in import order, unwelded as imported; so does every mesh
parented to one of its bones (how game and mechanical rigs attach rigid pieces: the robot's
head, torso and limbs), its truth that bone.

    PY=python-with-bpy   # pip install bpy==4.5.4 (Python 3.11); not used by CI
    $PY scripts/asset_to_set.py ASSET.glb OUTDIR ACTION [K=14]

Formats Blender does not import (DirectX .x, SMD, ...) convert first with the assimp command
line tool (Debian: assimp-utils): `assimp export model.x model.glb -fglb2`. The README's
"Pieces that share no edge" (under Quality) made its sets this way from Debian's
assimp-testmodels.
"""
import os
import sys

import bpy


def main():
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    if len(args) not in (3, 4):
        sys.exit(__doc__)
    path, out, action = args[:3]
    frames = int(args[3]) if len(args) == 4 else 14
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if path.lower().endswith(".fbx"):
        bpy.ops.import_scene.fbx(filepath=path)
    else:
        bpy.ops.import_scene.gltf(filepath=path)
    skinned = [o for o in bpy.data.objects
               if o.type == "MESH" and any(m.type == "ARMATURE" and m.object for m in o.modifiers)]
    if not skinned:
        sys.exit(f"asset_to_set.py: {path}: no mesh bound to an armature")
    rig = next(m.object for m in skinned[0].modifiers if m.type == "ARMATURE")
    meshes = [o for o in bpy.data.objects if o in skinned or (
        o.type == "MESH" and o.parent is rig and o.parent_type == "BONE" and o.parent_bone)]
    if action not in bpy.data.actions:
        sys.exit(f"asset_to_set.py: {path}: no action {action!r}; it has "
                 + ", ".join(a.name for a in bpy.data.actions))
    act = bpy.data.actions[action]
    rig.animation_data_create().action = act
    for o in bpy.data.objects:  # importers may animate the nodes above the meshes too
        if o.animation_data and o is not rig:
            o.animation_data.action = act
    bones = [b.name for b in rig.data.bones]

    faces, labels, offset = [], [], 0
    for o in meshes:
        group = {g.index: g.name for g in o.vertex_groups}
        if o not in skinned:  # rigid on its parent bone
            labels += [bones.index(o.parent_bone)] * len(o.data.vertices)
        for v in (o.data.vertices if o in skinned else []):
            w = [(g.weight, bones.index(group[g.group])) for g in v.groups
                 if group.get(g.group) in bones and g.weight > 0]
            if not w:
                sys.exit(f"asset_to_set.py: {path}: {o.name} vertex {v.index} has no bone weight")
            labels.append(max(w, key=lambda x: (x[0], -x[1]))[1])  # ties: the lower bone
        faces += [[offset + i for i in p.vertices] for p in o.data.polygons]
        offset += len(o.data.vertices)

    def world():
        dg = bpy.context.evaluated_depsgraph_get()
        co = []
        for o in meshes:
            ev = o.evaluated_get(dg)
            me = ev.to_mesh()
            if len(me.vertices) != len(o.data.vertices):
                sys.exit(f"asset_to_set.py: {path}: {o.name}'s modifiers change its vertex count")
            co += [tuple(ev.matrix_world @ v.co) for v in me.vertices]
            ev.to_mesh_clear()
        return co

    def write(name, co):
        with open(os.path.join(out, name), "w") as f:
            f.write(f"# {os.path.basename(path)}, action {action} (asset_to_set.py)\n")
            f.write("".join(f"v {c[0]:.6f} {c[1]:.6f} {c[2]:.6f}\n" for c in co))
            f.write("".join("f " + " ".join(str(i + 1) for i in fc) + "\n" for fc in faces))

    os.makedirs(os.path.join(out, "poses"), exist_ok=True)
    rig.data.pose_position = "REST"
    bpy.context.view_layer.update()
    write("rest.obj", world())
    rig.data.pose_position = "POSE"
    first, last = act.frame_range
    for k in range(frames):
        t = first + (last - first) * k / max(frames - 1, 1)
        bpy.context.scene.frame_set(int(t), subframe=t - int(t))
        write(os.path.join("poses", f"{k:03d}.obj"), world())
    with open(os.path.join(out, "gt_vertex_labels.txt"), "w") as f:
        f.write("".join(f"{l}\n" for l in labels))
    with open(os.path.join(out, "joints.txt"), "w") as f:
        f.write("".join(f"{i} {n}\n" for i, n in enumerate(bones)))
    with open(os.path.join(out, "bone_parents.txt"), "w") as f:  # for joint_tree_quality.py
        f.write("".join(f"{i} {bones.index(b.parent.name) if b.parent else -1}\n"
                        for i, b in enumerate(rig.data.bones)))
    print(f"{out}: {len(labels)} vertices, {len(faces)} faces, {len(set(labels))} of "
          f"{len(bones)} bones own vertices, {frames} poses of {action}")


if __name__ == "__main__":
    main()
