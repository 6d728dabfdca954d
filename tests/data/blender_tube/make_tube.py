"""Writes the Blender fixture for tests/weld.rs and tests/interchange.rs (bpy 4.5.4, Python 3.11):
a 3-bone skinned tube, one UV island per bone, whose seams (a line along the tube and a ring
at each joint) are split into separate vertices (as glTF/FBX/game exports and Blender's Edge
Split give), exported as OBJ poses (frames 1-4, triangulated), and the same
scene as .glb, .fbx and .abc for the foreign-format checks.
usage: /work/venvs/bpy/bin/python tests/data/blender_tube/make_tube.py  (not run in CI)"""
import math, os
import bpy, bmesh

here = os.path.dirname(os.path.abspath(__file__))
bpy.ops.wm.read_factory_settings(use_empty=True)
sc = bpy.context.scene
sc.frame_start, sc.frame_end = 1, 4

# Tube along z: 6 sides, 10 rings, height 3 (one unit per bone), open ends, triangulated once
# (so every pose has the same triangles).
bpy.ops.mesh.primitive_cylinder_add(vertices=6, radius=0.3, depth=3.0, location=(0, 0, 0),
                                    end_fill_type='NOTHING')
tube = bpy.context.object
tube.name = 'tube'
bm = bmesh.new()
bm.from_mesh(tube.data)
bmesh.ops.translate(bm, vec=(0, 0, 1.5), verts=bm.verts)  # z from 0 to 3, as the bones
bmesh.ops.subdivide_edges(bm, edges=[e for e in bm.edges if abs(e.verts[0].co.z - e.verts[1].co.z) > 1e-6],
                          cuts=8, use_grid_fill=False)
bmesh.ops.triangulate(bm, faces=bm.faces[:], quad_method='FIXED')
# The UV seam: the vertical edge line at the smallest angle, split into separate vertices.
def angle(v):
    return math.atan2(v.co.y, v.co.x)
line = min({round(angle(v), 4) for v in bm.verts})
def on_seam(e):
    along = all(abs(angle(v) - line) < 1e-3 for v in e.verts)
    ring = any(all(abs(v.co.z - j) < 1e-4 for v in e.verts) for j in (1.0, 2.0))
    return along or ring
seam = [e for e in bm.edges if on_seam(e)]
for e in seam:
    e.seam = True
bmesh.ops.split_edges(bm, edges=seam)
bm.to_mesh(tube.data)
bm.free()

# Armature: three bones up the tube, hard weights with a blend of ±0.25 around each joint.
bpy.ops.object.armature_add(location=(0, 0, 0))
arm = bpy.context.object
bpy.ops.object.mode_set(mode='EDIT')
bones = arm.data.edit_bones
b0 = bones[0]
b0.name, b0.head, b0.tail = 'b0', (0, 0, 0), (0, 0, 1)
prev = b0
for i in (1, 2):
    b = bones.new(f'b{i}')
    b.head, b.tail, b.parent, b.use_connect = (0, 0, i), (0, 0, i + 1), prev, True
    prev = b
bpy.ops.object.mode_set(mode='OBJECT')
groups = [tube.vertex_groups.new(name=f'b{i}') for i in range(3)]
for v in tube.data.vertices:
    z = v.co.z
    for i, g in enumerate(groups):
        lo, hi = i - 0.25, i + 1 + 0.25
        w = max(0.0, min(1.0, (z - lo) / 0.5, (hi - z) / 0.5)) if i not in (0, 2) else (
            max(0.0, min(1.0, (hi - z) / 0.5)) if i == 0 else max(0.0, min(1.0, (z - lo) / 0.5)))
        if w > 0:
            g.add([v.index], w, 'REPLACE')
mod = tube.modifiers.new('armature', 'ARMATURE')
mod.object = arm

# Motion: the upper bones bend about x, frames 1-4.
for f, (a1, a2) in enumerate([(0, 0), (15, -10), (30, -25), (45, -40)], start=1):
    for name, a in (('b1', a1), ('b2', a2)):
        pb = arm.pose.bones[name]
        pb.rotation_mode = 'XYZ'
        pb.rotation_euler = (math.radians(a), 0, 0)
        pb.keyframe_insert('rotation_euler', frame=f)

bpy.ops.object.select_all(action='DESELECT')
tube.select_set(True)
bpy.context.view_layer.objects.active = tube
bpy.ops.wm.obj_export(filepath=os.path.join(here, 'tube.obj'), export_animation=True,
                      start_frame=1, end_frame=4, apply_modifiers=True,
                      export_normals=False, export_uv=False, export_materials=False,
                      export_selected_objects=True)
bpy.ops.export_scene.gltf(filepath=os.path.join(here, 'tube.glb'), export_animations=False)
bpy.ops.export_scene.fbx(filepath=os.path.join(here, 'tube.fbx'), bake_anim=False)
bpy.ops.wm.alembic_export(filepath=os.path.join(here, 'tube.abc'), start=1, end=2)
print('tube vertices', len(tube.data.vertices), 'faces', len(tube.data.polygons))
