"""Builds the USD stages the integration tests segment (usd-core, numpy).

    build_stage.py mesh OUT --counts C.npy --indices I.npy --frames P.npy [--holes H.npy]
                   [--start T0] [--tcps N] [--second] [--static-prop] [--changing-topology]
                   [--turned-face] [--changing-points] [--instanced]
    build_stage.py skel OUT [--held] [--placed] [--bad-influences] [--z-up] [--turned-up]

`mesh`: /World/Char/Body with the given topology and one points time sample per frame
(P.npy is frames x vertices x 3 float32) at time codes T0, T0+1, ...; --second adds
/World/Char/Twin, the same animation moved 5 units along z; --static-prop adds /World/Prop, an
unanimated mesh; --changing-topology time-samples faceVertexCounts with a change at the last frame;
--turned-face time-samples faceVertexIndices with the first face's indices turned by one at the
last frame (same counts, other indices: a triangulated export's flipped diagonal looks like this);
--changing-points gives the last frame's points one extra (unused) point, the faces unchanged;
--instanced authors the meshes under the class /Proto and makes /World/Char an instanceable
reference to it, so /World/Char/Body (and Twin) are instance proxies.
`skel`: /World/Rig (SkelRoot) with a three-joint Skeleton, a SkelAnimation bending it over 12
time codes, and /World/Rig/Body, a tube rigidly bound ring by ring to the joints. Prints the
joint each face is bound to, as JSON, on stdout. --held: the last joint stays bent at 0.9 rad
against the middle one at every time code (bind pose straight), as a game character's planted leg;
--placed: the Skeleton and the mesh have transforms of their own (the skeleton scaled by 2), the
binding a geomBindTransform, and time code 1 is the bind pose exactly; --bad-influences: fewer
jointIndices than points; --z-up: the stage's upAxis is Z; --turned-up: the points stay Z-up and
/World turns them Y-up (Blender's "convert orientation" export).
"""

import argparse
import json
import math

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt


def new_stage(out, start, end, tcps):
    stage = Usd.Stage.CreateNew(out)
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(end)
    stage.SetTimeCodesPerSecond(tcps)
    stage.SetFramesPerSecond(tcps)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    return stage


def animated_mesh(stage, path, counts, indices, frames, start, offset=(0.0, 0.0, 0.0)):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts.astype(np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices.astype(np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    points = mesh.CreatePointsAttr()
    shift = np.asarray(offset, dtype=np.float32)
    for i, frame in enumerate(frames):
        points.Set(Vt.Vec3fArray.FromNumpy(frame + shift), Usd.TimeCode(start + i))
    return mesh


def build_mesh(args):
    counts, indices = np.load(args.counts), np.load(args.indices)
    frames = np.load(args.frames).astype(np.float32)
    stage = new_stage(args.out, args.start, args.start + len(frames) - 1, args.tcps)
    if args.instanced:
        # /World/Char is an instance of /Proto: its Body (and Twin) are instance proxies.
        stage.CreateClassPrim("/Proto")
        char = UsdGeom.Xform.Define(stage, "/World/Char").GetPrim()
        char.GetReferences().AddInternalReference("/Proto")
        char.SetInstanceable(True)
    else:
        UsdGeom.Xform.Define(stage, "/World/Char")
    char_path = "/Proto" if args.instanced else "/World/Char"
    mesh = animated_mesh(stage, f"{char_path}/Body", counts, indices, frames, args.start)
    if args.holes:
        mesh.CreateHoleIndicesAttr(Vt.IntArray.FromNumpy(np.load(args.holes).astype(np.int32)))
    if args.second:
        animated_mesh(stage, f"{char_path}/Twin", counts, indices, frames, args.start, (0.0, 0.0, 5.0))
    if args.static_prop:
        prop = UsdGeom.Mesh.Define(stage, "/World/Prop")
        prop.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
        prop.CreateFaceVertexCountsAttr([3])
        prop.CreateFaceVertexIndicesAttr([0, 1, 2])
    if args.moving_prop:
        # A rigid prop under an Xform that moves: transforms animated, points not.
        holder = UsdGeom.Xform.Define(stage, "/World/Holder")
        move = holder.AddTranslateOp()
        for t in (args.start, args.start + 3):
            move.Set(Gf.Vec3d(t, 0, 0), Usd.TimeCode(t))
        prop = UsdGeom.Mesh.Define(stage, "/World/Holder/Prop")
        prop.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
        prop.CreateFaceVertexCountsAttr([3])
        prop.CreateFaceVertexIndicesAttr([0, 1, 2])
    if args.changing_topology:
        attr = mesh.GetFaceVertexCountsAttr()
        attr.Set(Vt.IntArray.FromNumpy(counts.astype(np.int32)), Usd.TimeCode(args.start))
        changed = counts.astype(np.int32).copy()
        changed[0], changed[1] = changed[0] + 1, changed[1] - 1
        attr.Set(Vt.IntArray.FromNumpy(changed), Usd.TimeCode(args.start + len(frames) - 1))
    if args.turned_face:
        attr = mesh.GetFaceVertexIndicesAttr()
        attr.Set(Vt.IntArray.FromNumpy(indices.astype(np.int32)), Usd.TimeCode(args.start))
        turned = indices.astype(np.int32).copy()
        turned[:counts[0]] = np.roll(turned[:counts[0]], 1)
        attr.Set(Vt.IntArray.FromNumpy(turned), Usd.TimeCode(args.start + len(frames) - 1))
    if args.changing_points:
        last = np.concatenate([frames[-1], frames[-1][:1]])
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(last), Usd.TimeCode(args.start + len(frames) - 1))
    stage.GetRootLayer().Save()


def build_skel(args):
    """A tube along x skinned to three joints, bent at two elbows over 12 time codes."""
    links, rings_per_link, sides, radius, length = 3, 10, 12, 0.2, 1.0
    rings = links * rings_per_link + 1
    stage = new_stage(args.out, 1, 12, 24)
    if args.z_up:
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    if args.turned_up:
        UsdGeom.Xformable(stage.GetPrimAtPath("/World")).AddRotateXOp().Set(-90.0)
    root = UsdSkel.Root.Define(stage, "/World/Rig")
    skel = UsdSkel.Skeleton.Define(stage, "/World/Rig/Skel")
    joints = ["a", "a/b", "a/b/c"]
    skel.CreateJointsAttr(joints)
    rest = [Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(length * (j > 0), 0, 0)) for j in range(links)]
    skel.CreateRestTransformsAttr(rest)
    skel.CreateBindTransformsAttr([Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(length * j, 0, 0)) for j in range(links)])
    anim = UsdSkel.Animation.Define(stage, "/World/Rig/Skel/Anim")
    anim.CreateJointsAttr(joints)
    anim.CreateTranslationsAttr(Vt.Vec3fArray([Gf.Vec3f(length * (j > 0), 0, 0) for j in range(links)]))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * links))
    rotations = anim.CreateRotationsAttr()
    for t in range(1, 13):
        phase = 2 * math.pi * t / 12
        quats = [Gf.Quatf(1, 0, 0, 0)]
        for j in (1, 2):
            angle = 0.6 * math.sin(phase + 1.3 * j)
            tilt = 0.4 * math.cos(2 * phase + j)
            if args.held and j == 2:
                angle, tilt = 0.9, 0.0
            if args.placed and t == 1:
                angle, tilt = 0.0, 0.0
            q = Gf.Rotation(Gf.Vec3d(0, 0, 1), math.degrees(angle)) * Gf.Rotation(Gf.Vec3d(0, 1, 0), math.degrees(tilt))
            quats.append(Gf.Quatf(q.GetQuat()))
        rotations.Set(Vt.QuatfArray(quats), Usd.TimeCode(t))
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])

    mesh = UsdGeom.Mesh.Define(stage, "/World/Rig/Body")
    points, joint_of_vertex = [], []
    for r in range(rings):
        x = r * length / rings_per_link
        for s in range(sides):
            phi = 2 * math.pi * s / sides
            points.append(Gf.Vec3f(x, radius * math.cos(phi), radius * math.sin(phi)))
            joint_of_vertex.append(min(r // rings_per_link, links - 1))
    counts, indices, face_joint = [], [], []
    for r in range(rings - 1):
        for s in range(sides):
            a, b = r * sides + s, r * sides + (s + 1) % sides
            counts.append(4)
            indices.extend([a, a + sides, b + sides, b])
            face_joint.append(min(r // rings_per_link, links - 1))
    mesh.CreatePointsAttr(points)
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    # --bad-influences: fewer joint indices than points, which UsdSkel cannot skin.
    binding.CreateJointIndicesPrimvar(constant=False, elementSize=1).Set(
        joint_of_vertex[:10] if args.bad_influences else joint_of_vertex)
    binding.CreateJointWeightsPrimvar(constant=False, elementSize=1).Set([1.0] * len(points))
    if args.placed:
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0.0, 0.25, -0.5)))
        skel_xf = UsdGeom.Xformable(skel.GetPrim())
        skel_xf.AddTranslateOp().Set(Gf.Vec3d(3.0, -1.0, 2.0))
        skel_xf.AddRotateZOp().Set(30.0)
        skel_xf.AddScaleOp().Set(Gf.Vec3f(2.0, 2.0, 2.0))
        UsdGeom.Xformable(mesh.GetPrim()).AddTranslateOp().Set(Gf.Vec3d(-1.5, 0.5, 0.0))
    else:
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    if args.hat:
        # A second mesh skinned to the same skeleton, rigidly to the last joint, sitting on it (a hat, a visor).
        hat = UsdGeom.Mesh.Define(stage, "/World/Rig/Hat")
        corners = [Gf.Vec3f(2.6 + 0.2 * (i & 1), 0.19 + 0.2 * (i >> 1 & 1), -0.1 + 0.2 * (i >> 2)) for i in range(8)]
        hat.CreatePointsAttr(corners)
        hat.CreateFaceVertexCountsAttr([4] * 6)
        hat.CreateFaceVertexIndicesAttr([0, 2, 3, 1, 4, 5, 7, 6, 0, 1, 5, 4, 2, 6, 7, 3, 0, 4, 6, 2, 1, 3, 7, 5])
        hat_binding = UsdSkel.BindingAPI.Apply(hat.GetPrim())
        hat_binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
        hat_binding.CreateJointIndicesPrimvar(constant=False, elementSize=1).Set([links - 1] * 8)
        hat_binding.CreateJointWeightsPrimvar(constant=False, elementSize=1).Set([1.0] * 8)
        hat_binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    assert root
    stage.GetRootLayer().Save()
    print(json.dumps({"face_joint": face_joint, "vertices": len(points)}))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("kind", choices=["mesh", "skel"])
    parser.add_argument("out")
    parser.add_argument("--counts")
    parser.add_argument("--indices")
    parser.add_argument("--frames")
    parser.add_argument("--holes")
    parser.add_argument("--start", type=float, default=1.0)
    parser.add_argument("--tcps", type=float, default=24.0)
    parser.add_argument("--second", action="store_true")
    parser.add_argument("--static-prop", action="store_true")
    parser.add_argument("--moving-prop", action="store_true")
    parser.add_argument("--changing-topology", action="store_true")
    parser.add_argument("--turned-face", action="store_true")
    parser.add_argument("--changing-points", action="store_true")
    parser.add_argument("--instanced", action="store_true")
    parser.add_argument("--held", action="store_true")
    parser.add_argument("--placed", action="store_true")
    parser.add_argument("--bad-influences", action="store_true")
    parser.add_argument("--z-up", action="store_true")
    parser.add_argument("--turned-up", action="store_true")
    parser.add_argument("--hat", action="store_true")
    args = parser.parse_args()
    (build_mesh if args.kind == "mesh" else build_skel)(args)


if __name__ == "__main__":
    main()
