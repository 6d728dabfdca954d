#!/usr/bin/env python3
"""Procedural skinned characters as ground-truth sets (Blender as a Python module): a low-poly
quadruped, a film-resolution biped with fingers, and a spider at two resolutions.

    PY=python-with-bpy   # pip install bpy==4.5.4 (Python 3.11); not used by CI
    $PY scripts/make_skinned_characters.py OUTDIR [quad-lowpoly] [biped-film] [spider-mid] [spider-lowpoly]

Per character: an armature from a bone table; a body from the Skin modifier over a vertex/edge
skeleton that follows the bones (per-vertex radii), Subdivision Surface, applied and triangulated;
automatic (heat) weights via parent_set(ARMATURE_AUTO), nearest-bone fallback for vertices heat
weighting left without weights; seeded random poses evaluated through the depsgraph (world space).
Writes OUTDIR/<name>/{rest.obj,poses/NNN.obj,gt_vertex_labels.txt,joints.txt,weights_sparse.txt}.
"""
import math
import os
import random
import sys

import bpy  # noqa: first, it sets up bmesh/mathutils
import bmesh
from mathutils import Euler, Vector

OUT = "."


# ----------------------------------------------------------------------------------------------
# characters: bones = (name, head, tail, parent, r_head, r_tail, segments, kind)
# kind picks the pose ranges (degrees) used by the animation.

def mirror(bones):
    out = []
    for b in bones:
        out.append(b)
        name, h, t, p, rh, rt, n, kind = b
        if ".L" in name:
            m = lambda v: (-v[0], v[1], v[2])
            out.append((name.replace(".L", ".R"), m(h), m(t),
                        p.replace(".L", ".R") if p else p, rh, rt, n, kind))
    return out


def quadruped():
    # facing -Y, Z up, about 1 unit tall at the head; a fox/dog-like build
    B = [
        ("spine_hips", (0, 0.42, 0.60), (0, 0.14, 0.62), None, 0.13, 0.14, 1, "spine"),
        ("spine_mid", (0, 0.14, 0.62), (0, -0.14, 0.63), "spine_hips", 0.14, 0.15, 1, "spine"),
        ("spine_chest", (0, -0.14, 0.63), (0, -0.40, 0.66), "spine_mid", 0.15, 0.15, 1, "spine"),
        ("neck", (0, -0.40, 0.66), (0, -0.56, 0.84), "spine_chest", 0.11, 0.09, 1, "neck"),
        ("head", (0, -0.56, 0.84), (0, -0.84, 0.80), "neck", 0.11, 0.035, 2, "head"),
        ("ear.L", (0.05, -0.58, 0.92), (0.09, -0.57, 1.05), "head", 0.04, 0.008, 1, "ear"),
        ("thigh.L", (0.11, 0.40, 0.54), (0.12, 0.30, 0.32), "spine_hips", 0.075, 0.05, 1, "upper"),
        ("shin.L", (0.12, 0.30, 0.32), (0.12, 0.40, 0.12), "thigh.L", 0.045, 0.032, 1, "lower"),
        ("hfoot.L", (0.12, 0.40, 0.12), (0.12, 0.30, 0.025), "shin.L", 0.03, 0.03, 1, "foot"),
        ("upperarm.L", (0.11, -0.36, 0.56), (0.12, -0.33, 0.33), "spine_chest", 0.07, 0.045, 1, "upper"),
        ("forearm.L", (0.12, -0.33, 0.33), (0.12, -0.35, 0.10), "upperarm.L", 0.04, 0.03, 1, "lower"),
        ("ffoot.L", (0.12, -0.35, 0.10), (0.12, -0.44, 0.025), "forearm.L", 0.03, 0.03, 1, "foot"),
        ("tail1", (0, 0.50, 0.62), (0, 0.68, 0.64), "spine_hips", 0.06, 0.07, 1, "tail"),
        ("tail2", (0, 0.68, 0.64), (0, 0.86, 0.60), "tail1", 0.07, 0.055, 1, "tail"),
        ("tail3", (0, 0.86, 0.60), (0, 1.04, 0.52), "tail2", 0.055, 0.01, 2, "tail"),
    ]
    return dict(name="quad-lowpoly", bones=mirror(B), subsurf=1, decimate=0.55,
                ranges={"spine": ((12, 8, 12), 0)}, hinge_sign={"shin": -1, "forearm": 1})


def biped():
    # facing -Y, Z up, 1.85 tall, arms in an A-pose
    B = [
        ("hips", (0, 0, 0.98), (0, 0.0, 1.10), None, 0.15, 0.14, 2, "spine"),
        ("spine1", (0, 0, 1.10), (0, 0.0, 1.24), "hips", 0.14, 0.13, 2, "spine"),
        ("spine2", (0, 0, 1.24), (0, 0.0, 1.38), "spine1", 0.13, 0.15, 2, "spine"),
        ("spine3", (0, 0, 1.38), (0, 0.0, 1.52), "spine2", 0.15, 0.13, 2, "spine"),
        ("neck", (0, 0, 1.52), (0, -0.01, 1.63), "spine3", 0.055, 0.05, 3, "neck"),
        ("head", (0, -0.01, 1.63), (0, -0.01, 1.86), "neck", 0.085, 0.07, 3, "head"),
        ("clavicle.L", (0.04, 0, 1.47), (0.17, 0.01, 1.49), "spine3", 0.07, 0.06, 3, "clav"),
        ("upperarm.L", (0.19, 0.01, 1.47), (0.36, 0.03, 1.21), "clavicle.L", 0.055, 0.042, 4, "upper"),
        ("forearm.L", (0.36, 0.03, 1.21), (0.52, 0.0, 0.99), "upperarm.L", 0.04, 0.03, 4, "lower"),
        ("hand.L", (0.52, 0.0, 0.99), (0.58, -0.005, 0.905), "forearm.L", 0.028, 0.026, 3, "hand"),
        ("finger1a.L", (0.585, 0.005, 0.895), (0.607, 0.005, 0.862), "hand.L", 0.013, 0.012, 2, "finger"),
        ("finger1b.L", (0.607, 0.005, 0.862), (0.625, 0.005, 0.832), "finger1a.L", 0.012, 0.009, 2, "finger"),
        ("thumb_a.L", (0.56, -0.035, 0.925), (0.575, -0.065, 0.90), "hand.L", 0.013, 0.012, 2, "finger"),
        ("thumb_b.L", (0.575, -0.065, 0.90), (0.588, -0.09, 0.878), "thumb_a.L", 0.012, 0.009, 2, "finger"),
        ("thigh.L", (0.10, 0, 0.96), (0.11, 0.0, 0.53), "hips", 0.09, 0.06, 5, "upper"),
        ("shin.L", (0.11, 0.0, 0.53), (0.12, 0.02, 0.09), "thigh.L", 0.055, 0.04, 5, "lower"),
        ("foot.L", (0.12, 0.02, 0.09), (0.125, -0.15, 0.03), "shin.L", 0.045, 0.035, 4, "foot"),
    ]
    return dict(name="biped-film", bones=mirror(B), subsurf=3, hinge_sign={"shin": -1, "forearm": 1})


def spider(name="spider-mid", subsurf=2, decimate=None):
    # facing -Y, Z up, body 0.2 above the ground; eight legs of three links each, 27 bones
    B = [
        ("abdomen", (0, 0.30, 0.22), (0, 0.62, 0.26), None, 0.13, 0.06, 2, "spine"),
        ("thorax", (0, 0.30, 0.22), (0, 0.05, 0.22), "abdomen", 0.10, 0.08, 2, "spine"),
        ("head", (0, 0.05, 0.22), (0, -0.08, 0.21), "thorax", 0.07, 0.04, 2, "head"),
    ]
    for i, y in enumerate([0.08, 0.16, 0.24, 0.31]):
        leg, fwd = f"leg{i}", (1.5 - i) * 0.12
        knee, ankle, tip = (0.22, y - fwd, 0.34), (0.40, y - 1.6 * fwd, 0.22), (0.50, y - 2 * fwd, 0.01)
        B += [
            (f"{leg}a.L", (0.06, y, 0.22), knee, "thorax", 0.025, 0.02, 1, "upper"),
            (f"{leg}b.L", knee, ankle, f"{leg}a.L", 0.02, 0.016, 1, "lower"),
            (f"{leg}c.L", ankle, tip, f"{leg}b.L", 0.016, 0.008, 1, "foot"),
        ]
    ch = dict(name=name, bones=mirror(B), subsurf=subsurf, hinge_sign={"lower": 1})
    if decimate:
        ch["decimate"] = decimate
    return ch


# pose ranges per kind: (x, y, z) half-ranges in degrees, and a bias on x for hinge joints
RANGES = {
    "spine": ((20, 15, 20), 0),
    "neck": ((30, 20, 30), 0),
    "head": ((35, 25, 40), 0),
    "ear": ((30, 20, 30), 0),
    "clav": ((15, 10, 15), 0),
    "upper": ((50, 25, 35), 0),
    "lower": ((35, 8, 10), 35),     # hinge: bend 0..70 around local x
    "foot": ((30, 10, 15), 0),
    "hand": ((40, 20, 30), 0),
    "finger": ((30, 5, 8), 35),     # curl
    "tail": ((35, 15, 40), 0),
}


# ----------------------------------------------------------------------------------------------

def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def build_armature(ch):
    arm = bpy.data.armatures.new(ch["name"] + "-rig")
    rig = bpy.data.objects.new(ch["name"] + "-rig", arm)
    bpy.context.scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    rig.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    eb = {}
    for name, h, t, p, *_ in ch["bones"]:
        b = arm.edit_bones.new(name)
        b.head, b.tail = Vector(h), Vector(t)
        b.roll = 0.0
        if p:
            b.parent = eb[p]
            b.use_connect = (Vector(eb[p].tail) - Vector(h)).length < 1e-6
        eb[name] = b
    # a consistent roll: local x as close to world x as possible (hinges bend around it)
    for b in arm.edit_bones:
        b.align_roll(Vector((0, 0, 1)) if abs(b.vector.normalized().z) < 0.9 else Vector((0, -1, 0)))
    bpy.ops.object.mode_set(mode="OBJECT")
    return rig


def build_skeleton_mesh(ch):
    """Vertices along every bone (segments per bone), edges between them, and a connector edge
    from a non-connected child's head to the nearest skeleton vertex of its parent."""
    verts, radii, edges = [], [], []
    key = {}
    bone_nodes = {}

    def node(p, r):
        k = tuple(round(c, 5) for c in p)
        if k not in key:
            key[k] = len(verts)
            verts.append(Vector(p))
            radii.append(r)
        return key[k]

    for name, h, t, p, rh, rt, n, _ in ch["bones"]:
        h, t = Vector(h), Vector(t)
        ids = []
        if p:
            hk = tuple(round(c, 5) for c in h)
            if hk not in key:
                par = bone_nodes[p]
                near = min(par, key=lambda i: (verts[i] - h).length)
                ids_head = node(h, rh)
                edges.append((near, ids_head))
        for s in range(n + 1):
            f = s / n
            ids.append(node(h.lerp(t, f), rh + (rt - rh) * f))
        edges += list(zip(ids[:-1], ids[1:]))
        bone_nodes[name] = ids
    me = bpy.data.meshes.new(ch["name"] + "-skel")
    me.from_pydata([tuple(v) for v in verts], edges, [])
    obj = bpy.data.objects.new(ch["name"], me)
    bpy.context.scene.collection.objects.link(obj)
    mod = obj.modifiers.new("skin", "SKIN")
    mod.branch_smoothing = 0.5
    if not me.skin_vertices:
        me.skin_vertices.new()
    sv = me.skin_vertices[0].data
    for i, r in enumerate(radii):
        sv[i].radius = (r, r)
        sv[i].use_root = (i == 0)
    sub = obj.modifiers.new("subsurf", "SUBSURF")
    sub.levels = sub.render_levels = ch["subsurf"]
    if ch.get("decimate"):
        dec = obj.modifiers.new("decimate", "DECIMATE")
        dec.decimate_type = "COLLAPSE"
        dec.ratio = ch["decimate"]
        dec.use_collapse_triangulate = True
    return obj


def apply_modifiers(obj):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    me = bpy.data.meshes.new_from_object(ev)
    old = obj.data
    obj.modifiers.clear()
    obj.data = me
    bpy.data.meshes.remove(old)
    bm = bmesh.new()
    bm.from_mesh(me)
    bmesh.ops.remove_doubles(bm, verts=bm.verts, dist=1e-6)
    loose = [v for v in bm.verts if not v.link_faces]
    if loose:
        print(f"  removing {len(loose)} loose skin vertices", flush=True)
        bmesh.ops.delete(bm, geom=loose, context="VERTS")
    bmesh.ops.triangulate(bm, faces=bm.faces, quad_method="BEAUTY", ngon_method="BEAUTY")
    bm.to_mesh(me)
    bm.free()
    me.update()


def check_mesh(me):
    bm = bmesh.new()
    bm.from_mesh(me)
    nonman_e = sum(1 for e in bm.edges if not e.is_manifold)
    loose_v = sum(1 for v in bm.verts if not v.link_faces)
    # connected components over faces
    seen, comps = set(), 0
    for v in bm.verts:
        if v.index in seen:
            continue
        comps += 1
        stack = [v]
        seen.add(v.index)
        while stack:
            x = stack.pop()
            for e in x.link_edges:
                o = e.other_vert(x)
                if o.index not in seen:
                    seen.add(o.index)
                    stack.append(o)
    bm.free()
    return dict(nonmanifold_edges=nonman_e, loose_verts=loose_v, components=comps)


def bind(obj, rig):
    bpy.ops.object.select_all(action="DESELECT")
    obj.select_set(True)
    rig.select_set(True)
    bpy.context.view_layer.objects.active = rig
    with bpy.context.temp_override(active_object=rig, object=rig,
                                   selected_objects=[obj, rig], selected_editable_objects=[obj, rig]):
        bpy.ops.object.parent_set(type="ARMATURE_AUTO")


def weights(obj, rig, bone_names):
    """Per vertex {bone index: weight}; vertices without any weight get nearest-bone weight."""
    gi = {g.index: bone_names.index(g.name) for g in obj.vertex_groups if g.name in bone_names}
    W = []
    for v in obj.data.vertices:
        w = {}
        for g in v.groups:
            if g.group in gi and g.weight > 1e-6:
                w[gi[g.group]] = g.weight
        W.append(w)
    empty = [i for i, w in enumerate(W) if not w]
    if empty:
        arm = rig.data
        segs = [(Vector(b.head_local), Vector(b.tail_local)) for b in (arm.bones[n] for n in bone_names)]

        def dist(p, a, b):
            ab = b - a
            t = max(0.0, min(1.0, (p - a).dot(ab) / ab.dot(ab)))
            return (p - (a + ab * t)).length

        for i in empty:
            p = obj.data.vertices[i].co
            j = min(range(len(segs)), key=lambda k: dist(p, *segs[k]))
            W[i] = {j: 1.0}
            g = obj.vertex_groups[bone_names[j]]
            g.add([i], 1.0, "REPLACE")
    return W, len(empty)


def write_obj(path, co, faces, comment):
    with open(path, "w") as f:
        f.write(f"# {comment}\n")
        for c in co:
            f.write(f"v {c[0]:.6f} {c[1]:.6f} {c[2]:.6f}\n")
        for fc in faces:
            f.write("f " + " ".join(str(i + 1) for i in fc) + "\n")


def world_coords(obj):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    me = ev.to_mesh()
    mw = ev.matrix_world
    co = [tuple(mw @ v.co) for v in me.vertices]
    ev.to_mesh_clear()
    return co


def pose(rig, ch, rng, scale):
    for name, *_, kind in ch["bones"]:
        (rx, ry, rz), bias = ch.get("ranges", {}).get(kind, RANGES[kind])
        bias *= ch.get("hinge_sign", {}).get(name.split(".")[0], 1)
        pb = rig.pose.bones[name]
        pb.rotation_mode = "XYZ"
        ang = [bias + rng.uniform(-rx, rx), rng.uniform(-ry, ry), rng.uniform(-rz, rz)]
        pb.rotation_euler = Euler([math.radians(a * scale) for a in ang], "XYZ")
    root = rig.pose.bones[ch["bones"][0][0]]
    root.location = Vector([rng.uniform(-0.05, 0.05) * scale for _ in range(3)])
    bpy.context.view_layer.update()


def make(ch, nposes=14, seed=1):
    reset()
    names = [b[0] for b in ch["bones"]]
    rig = build_armature(ch)
    obj = build_skeleton_mesh(ch)
    apply_modifiers(obj)
    me = obj.data
    info = check_mesh(me)
    bind(obj, rig)
    W, fallback = weights(obj, rig, names)
    mod = [m for m in obj.modifiers if m.type == "ARMATURE"]
    assert mod and mod[0].object == rig, "no armature modifier"
    folder = os.path.join(OUT, ch["name"])
    os.makedirs(os.path.join(folder, "poses"), exist_ok=True)
    faces = [tuple(p.vertices) for p in me.polygons]
    nv = len(me.vertices)
    # rest pose: pose position REST
    rig.data.pose_position = "REST"
    bpy.context.view_layer.update()
    rest = world_coords(obj)
    write_obj(os.path.join(folder, "rest.obj"), rest, faces, f"{ch['name']}: bind pose (make.py)")
    rig.data.pose_position = "POSE"
    rng = random.Random(seed)
    for k in range(nposes):
        pose(rig, ch, rng, 0.15 if k == 0 else 1.0)
        co = world_coords(obj)
        assert len(co) == nv, "vertex count changed"
        write_obj(os.path.join(folder, "poses", f"{k:03d}.obj"), co, faces,
                  f"{ch['name']}: pose {k} (make.py, seed {seed})")
    labels = [max(w, key=w.get) for w in W]
    with open(os.path.join(folder, "gt_vertex_labels.txt"), "w") as f:
        f.write("".join(f"{l}\n" for l in labels))
    with open(os.path.join(folder, "joints.txt"), "w") as f:
        f.write("".join(f"{i} {n}\n" for i, n in enumerate(names)))
    with open(os.path.join(folder, "weights_sparse.txt"), "w") as f:
        for i, w in enumerate(W):
            s = sum(w.values())
            for j in sorted(w):
                f.write(f"{i} {j} {w[j] / s:.6f}\n")
    maxw = sorted(max(w.values()) / sum(w.values()) for w in W)
    owners = len(set(labels))
    print(f"{ch['name']}: {nv} verts, {len(faces)} tris, {len(names)} bones, {owners} own vertices, "
          f"{fallback} vertices without heat weights (nearest-bone fallback), median max weight "
          f"{maxw[len(maxw) // 2]:.2f}, mesh {info}", flush=True)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: make_skinned_characters.py OUTDIR [quad-lowpoly] [biped-film] "
                 "[spider-mid] [spider-lowpoly]")
    OUT = sys.argv[1]
    seeds = {"quad-lowpoly": 7, "biped-film": 11, "spider-mid": 5, "spider-lowpoly": 5}
    which = sys.argv[2:] or list(seeds)
    for ch in (quadruped(), biped(), spider(), spider("spider-lowpoly", subsurf=1, decimate=0.5)):
        if ch["name"] in which:
            make(ch, seed=seeds[ch["name"]])
