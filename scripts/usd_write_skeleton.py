#!/usr/bin/env python3
"""Write the rigid motion `rigidseg motion` fitted as a UsdSkel layer.

    usd_write_skeleton.py FOLDER -o LAYER [--source STAGE --prim PATH] [--quiet]
    usd_write_skeleton.py FOLDER -o LAYER --source STAGE --together [--quiet]

FOLDER holds what `rigidseg motion --usd-out` hands over: motion.npy (float32 frames x segments x
4 x 4, row-major M with q = M [p; 1]), frames.npy (time codes), vertex_labels.npy, rest.npy
(vertices x 3), counts.npy and indices.npy (the topology) and skeleton.json ({"parents": parent
segment per segment, -1 for the root; "pivots": where each segment's joint sits in the rest pose
(the middle of its border with its parent; absent: the origin); "order": segments with parents
first; "stage": for a stage
of its own, "orientation" of the faces, "up_axis", "meters_per_unit" and "frames_per_second" or
null}).

With --source the layer sublayers STAGE and holds, over the mesh at PATH:
    SkelBindingAPI, rel skel:skeleton, primvars:skel:jointIndices / jointWeights (elementSize 1:
    one joint per vertex, weight 1), skel:joints, an identity primvars:skel:geomBindTransform,
    skel:skinningMethod classicLinear, and points = the rest pose (a default, which outranks the
    source's time samples, so skinning starts from the rest pose);
and beside the mesh a Skeleton "RigidSkeleton" (one joint per segment, each bound and at rest at
its pivot, a translation: bones start at the joints) with a SkelAnimation "RigidMotion" (translations and rotations per time code, unit
scales). The mesh's parent becomes a SkelRoot unless the mesh already is inside one. The
skeleton copies the mesh's own local transform, so skeleton space is the mesh's space.
Without --source the layer is a stage of its own: /Rigidseg (SkelRoot) holding Mesh, Skeleton
and its animation, with upAxis, metersPerUnit, the mesh's orientation and, when the cache states a
frame rate, timeCodesPerSecond and framesPerSecond from skeleton.json's "stage".

With --source STAGE --together (`rigidseg motion --usd-out` over meshes segmented together,
whose rest pose and motion are in world space), skeleton.json's "members" name each mesh and its
slice of the points ({"prim", "first_point", "points"}) and "rest_time" the time code of the
rest pose: the Skeleton "RigidSkeleton" goes under the meshes' common ancestor (made a SkelRoot
unless it is inside one), its transform reset to world space, and each mesh is bound to it with
its slice of the joints, its points the rest pose in its own space and its geomBindTransform its
local-to-world transform at rest_time (UsdSkel ignores a skinned mesh's own transforms).

Joint k is segment order[k], named seg<label>, its path the chain of names from the root. Joint s
at time t is W_s = M_s T(c_s) (M: the segment's rest-to-frame matrix, c: its pivot), so skinning
W_s B_s^-1 with the bind transform B_s = T(c_s) moves its vertices by M_s; its local transform is
W_parent^-1 W_s.

The layer is written to a temporary name, opened and checked (every mesh point bound to a joint
of the skeleton, joint order valid for UsdSkel), then renamed into place. Errors are one line on
stderr, "usd_write_skeleton.py: error: FILE: problem", exit status 2.
"""

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from usd_common import fail, instance_problem, one_line, require_usd  # noqa: E402

SKELETON = "RigidSkeleton"
ANIMATION = "RigidMotion"


class SkelError(Exception):
    """A problem with the inputs, reported as one line naming the file."""


def load(folder):
    import numpy as np
    data = {}
    for name in ("motion", "frames", "vertex_labels", "rest", "counts", "indices"):
        path = os.path.join(folder, name + ".npy")
        try:
            data[name] = np.load(path)
        except (OSError, ValueError) as e:
            raise SkelError(f"{path}: unreadable: {' '.join(str(e).split())}")
    try:
        with open(os.path.join(folder, "skeleton.json")) as f:
            data["skeleton"] = json.load(f)
    except (OSError, ValueError) as e:
        raise SkelError(f"{folder}/skeleton.json: unreadable: {e}")
    m = data["motion"]
    if m.ndim != 4 or m.shape[2:] != (4, 4) or m.shape[0] != len(data["frames"]):
        raise SkelError(f"{folder}/motion.npy: expected frames x segments x 4 x 4, got {m.shape}")
    return data


def joint_paths(parents, order):
    names = {}
    for s in order:
        p = parents[s]
        names[s] = f"seg{s}" if p < 0 else f"{names[p]}/seg{s}"
    return [names[s] for s in order]


def quaternions(r):
    """Unit quaternions (x, y, z, w) of rotation matrices r[..., 3, 3] (column-vector convention)."""
    import numpy as np
    m = r.reshape(-1, 3, 3).astype(np.float64)
    t = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    q = np.empty((len(m), 4))
    # Shepperd: divide by the largest of 4w², 4x², 4y², 4z².
    cases = np.argmax(np.stack([t, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1), axis=1)
    for case in range(4):
        i = cases == case
        a = m[i]
        if case == 0:
            s = 2.0 * np.sqrt(np.maximum(1.0 + t[i], 1e-300))
            q[i] = np.stack([(a[:, 2, 1] - a[:, 1, 2]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s,
                             (a[:, 1, 0] - a[:, 0, 1]) / s, 0.25 * s], axis=1)
        else:
            j, k, l = [(0, 1, 2), (1, 2, 0), (2, 0, 1)][case - 1]
            s = 2.0 * np.sqrt(np.maximum(1.0 + a[:, j, j] - a[:, k, k] - a[:, l, l], 1e-300))
            out = np.empty((len(a), 4))
            out[:, j] = 0.25 * s
            out[:, k] = (a[:, k, j] + a[:, j, k]) / s
            out[:, l] = (a[:, l, j] + a[:, j, l]) / s
            out[:, 3] = (a[:, l, k] - a[:, k, l]) / s
            q[i] = out
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(r.shape[:-2] + (4,))


def local_transforms(motion, parents, order, pivots):
    """Per frame, per joint (in `order`): local translation and rotation quaternion (x, y, z, w)
    of W_s = M_s T(c_s) under its parent's W_p: rotation R_p^T R_s, translation
    R_p^T (R_s c_s + t_s - t_p) - c_p."""
    import numpy as np
    m = motion.astype(np.float64)
    rot, trans = m[:, :, :3, :3], m[:, :, :3, 3]
    local_r = np.empty((m.shape[0], len(order), 3, 3))
    local_t = np.empty((m.shape[0], len(order), 3))
    for k, s in enumerate(order):
        p = parents[s]
        world_t = np.einsum("fij,j->fi", rot[:, s], pivots[s]) + trans[:, s]
        if p < 0:
            local_r[:, k], local_t[:, k] = rot[:, s], world_t
        else:
            rp_t = np.transpose(rot[:, p], (0, 2, 1))
            local_r[:, k] = rp_t @ rot[:, s]
            local_t[:, k] = np.einsum("fij,fj->fi", rp_t, world_t - trans[:, p]) - pivots[p]
    return local_t, quaternions(local_r)


def joint_pivots(data, segments):
    """The pivots skeleton.json gives (segments x 3), or the origin for each joint."""
    import numpy as np
    pivots = data["skeleton"].get("pivots")
    if pivots is None:
        return np.zeros((segments, 3))
    pivots = np.asarray(pivots, dtype=np.float64)
    if pivots.shape != (segments, 3) or not np.isfinite(pivots).all():
        raise SkelError(f"skeleton.json: pivots must be {segments} finite points")
    return pivots


def asset_path(target, layer_path):
    rel = os.path.relpath(os.path.abspath(target), os.path.dirname(os.path.abspath(layer_path)))
    rel = rel.replace(os.sep, "/")
    return rel if rel.startswith("../") else "./" + rel


def author_skeleton(stage, skel_path, joints, frames, local_t, local_q, rest):
    from pxr import Gf, Sdf, Usd, UsdSkel, Vt
    import numpy as np
    skel = UsdSkel.Skeleton.Define(stage, skel_path)
    n = len(joints)
    skel.CreateJointsAttr(Vt.TokenArray(joints))
    bind, local_rest = rest
    at = lambda c: Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*map(float, c)))  # noqa: E731
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([at(c) for c in bind]))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([at(c) for c in local_rest]))
    anim = UsdSkel.Animation.Define(stage, skel_path.AppendChild(ANIMATION))
    anim.CreateJointsAttr(Vt.TokenArray(joints))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * n))
    translations, rotations = anim.CreateTranslationsAttr(), anim.CreateRotationsAttr()
    for f, time in enumerate(frames):
        tc = Usd.TimeCode(float(time))
        translations.Set(Vt.Vec3fArray.FromNumpy(local_t[f].astype(np.float32)), tc)
        rotations.Set(Vt.QuatfArray.FromNumpy(local_q[f].astype(np.float32)), tc)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    assert isinstance(skel_path, Sdf.Path)
    return skel


def bind(mesh_prim, skel, joints, joint_of_vertex, rest):
    from pxr import Gf, UsdGeom, UsdSkel, Vt
    import numpy as np
    binding = UsdSkel.BindingAPI.Apply(mesh_prim)
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointsAttr(Vt.TokenArray(joints))
    binding.CreateJointIndicesPrimvar(constant=False, elementSize=1).Set(
        Vt.IntArray.FromNumpy(joint_of_vertex.astype(np.int32)))
    binding.CreateJointWeightsPrimvar(constant=False, elementSize=1).Set(
        Vt.FloatArray.FromNumpy(np.ones(len(joint_of_vertex), dtype=np.float32)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    binding.CreateSkinningMethodAttr("classicLinear")
    UsdGeom.Mesh(mesh_prim).GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(rest.astype(np.float32)))


def copy_local_transform(mesh_prim, skel, frames):
    """The skeleton takes the mesh's local transform, so skeleton space is mesh space."""
    from pxr import Gf, Usd, UsdGeom
    xf = UsdGeom.Xformable(mesh_prim)
    if not xf.GetOrderedXformOps() and not xf.GetResetXformStack():
        return
    op = UsdGeom.Xformable(skel.GetPrim()).AddTransformOp()
    if xf.GetResetXformStack():
        UsdGeom.Xformable(skel.GetPrim()).SetResetXformStack(True)
    if not xf.TransformMightBeTimeVarying():
        op.Set(Gf.Matrix4d(xf.GetLocalTransformation(Usd.TimeCode.Default())))
        return
    for time in frames:
        tc = Usd.TimeCode(float(time))
        op.Set(Gf.Matrix4d(xf.GetLocalTransformation(tc)), tc)


def open_source(args):
    """The source stage, refused when missing, unreadable, or when the output is one of its layers."""
    from pxr import Tf, Usd
    if not os.path.isfile(args.source):
        raise SkelError(f"{args.source}: no such file")
    try:
        source = Usd.Stage.Open(args.source)
    except Tf.ErrorException as e:
        raise SkelError(f"{args.source}: cannot open the stage: {one_line(e)}")
    out_real = os.path.realpath(args.output)
    if any(lyr.realPath and os.path.realpath(lyr.realPath) == out_real for lyr in source.GetUsedLayers()):
        raise SkelError(f"{args.output}: is a layer of the source stage; refusing to overwrite it")
    return source


def stage_over(layer, source, args):
    """`layer` over the source (its stage metadata copied), opened with the layer as edit target."""
    from pxr import Usd
    root = source.GetRootLayer()
    for key in ("upAxis", "metersPerUnit", "timeCodesPerSecond", "framesPerSecond", "startTimeCode", "endTimeCode"):
        if root.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, root.pseudoRoot.GetInfo(key))
    layer.subLayerPaths.append(asset_path(args.source, args.output))
    if source.GetDefaultPrim():
        layer.defaultPrim = source.GetDefaultPrim().GetName()
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(Usd.EditTarget(layer))
    return stage


def source_mesh(source, args, path):
    """The Mesh at `path` of the source stage, refused when missing or inside an instance."""
    from pxr import UsdGeom
    prim = source.GetPrimAtPath(path)
    if not prim or not prim.IsA(UsdGeom.Mesh):
        raise SkelError(f"{args.source}: no Mesh at {path}")
    problem = instance_problem(args.source, prim)
    if problem:
        raise SkelError(problem)
    return prim


def ensure_skel_root(stage, path):
    """Makes the prim at `path` a SkelRoot unless it or an ancestor already is one."""
    from pxr import UsdSkel
    ancestor = stage.GetPrimAtPath(path)
    while ancestor and not ancestor.IsPseudoRoot() and not ancestor.IsA(UsdSkel.Root):
        ancestor = ancestor.GetParent()
    if not ancestor or ancestor.IsPseudoRoot():
        stage.GetPrimAtPath(path).SetTypeName("SkelRoot")


def over_source(layer, args, data, joints, joint_of_vertex, local_t, local_q, rest):
    from pxr import Sdf, Usd, UsdGeom
    source = open_source(args)
    prim_path = Sdf.Path(args.prim)
    src_prim = source_mesh(source, args, prim_path)
    points = UsdGeom.Mesh(src_prim).GetPointsAttr()
    samples = points.GetTimeSamples()
    value = points.Get(Usd.TimeCode(samples[0]) if samples else Usd.TimeCode.Default())
    if value is None or len(value) != len(data["rest"]):
        raise SkelError(f"{args.source}: {args.prim} has {0 if value is None else len(value)} points but "
                        f"the motion is for {len(data['rest'])}")
    parent = prim_path.GetParentPath()
    if parent == Sdf.Path.absoluteRootPath:
        raise SkelError(f"{args.source}: {args.prim} is a root prim; UsdSkel needs it under a SkelRoot "
                        f"(put the mesh under an Xform)")
    skel_path = parent.AppendChild(SKELETON)
    if source.GetPrimAtPath(skel_path):
        raise SkelError(f"{args.source}: {skel_path} already exists")
    root = source.GetRootLayer()
    stage = stage_over(layer, source, args)
    ensure_skel_root(stage, parent)
    skel = author_skeleton(stage, skel_path, joints, data["frames"], local_t, local_q, rest)
    mesh_prim = stage.GetPrimAtPath(prim_path)
    bind(mesh_prim, skel, joints, joint_of_vertex, data["rest"])
    copy_local_transform(mesh_prim, skel, data["frames"])
    if root.dirty:
        raise SkelError(f"{args.source}: internal error: the source layer was edited in memory")
    return prim_path


def over_source_together(layer, args, data, joints, joint_of_vertex, local_t, local_q, rest):
    """The skeleton over the source for meshes segmented together; returns the meshes' paths."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel
    import numpy as np
    source = open_source(args)
    members = data["skeleton"].get("members") or []
    try:
        slices = [(Sdf.Path(m["prim"]), int(m["first_point"]), int(m["points"])) for m in members]
    except (KeyError, TypeError, ValueError) as e:
        raise SkelError(f"{args.folder}/skeleton.json: unreadable members: {e}")
    if not slices or sum(n for _, _, n in slices) != len(data["rest"]):
        raise SkelError(f"{args.folder}/skeleton.json: the members do not cover the {len(data['rest'])} points")
    rest_time = Usd.TimeCode(float(data["skeleton"].get("rest_time", 0.0)))
    common = slices[0][0]
    for path, first, count in slices:
        common = common.GetCommonPrefix(path)
        prim = source_mesh(source, args, path)
        value = UsdGeom.Mesh(prim).GetPointsAttr().Get(rest_time)
        if value is None or len(value) != count:
            raise SkelError(f"{args.source}: {path} has {0 if value is None else len(value)} points but the "
                            f"motion is for {count}")
    if common == Sdf.Path.absoluteRootPath:
        raise SkelError(f"{args.source}: the meshes lie under different root prims; UsdSkel needs them under "
                        "one SkelRoot")
    skel_path = common.AppendChild(SKELETON)
    if source.GetPrimAtPath(skel_path):
        raise SkelError(f"{args.source}: {skel_path} already exists")
    for path, _, _ in slices:
        p = source.GetPrimAtPath(path).GetParent()
        while p and p.GetPath() != common and p.GetPath().HasPrefix(common):
            if p.IsA(UsdSkel.Root):
                raise SkelError(f"{args.source}: {path} is inside the SkelRoot {p.GetPath()}, below the meshes' "
                                f"common ancestor {common}; one skeleton cannot bind meshes of two SkelRoots")
            p = p.GetParent()
    root = source.GetRootLayer()
    stage = stage_over(layer, source, args)
    ensure_skel_root(stage, common)
    skel = author_skeleton(stage, skel_path, joints, data["frames"], local_t, local_q, rest)
    # The motion is in world space: so is the skeleton.
    UsdGeom.Xformable(skel.GetPrim()).SetResetXformStack(True)
    for path, first, count in slices:
        to_world = UsdGeom.Xformable(source.GetPrimAtPath(path)).ComputeLocalToWorldTransform(rest_time)
        m = np.array(to_world.GetInverse(), dtype=np.float64)
        local = data["rest"][first:first + count].astype(np.float64) @ m[:3, :3] + m[3, :3]
        prim = stage.GetPrimAtPath(path)
        bind(prim, skel, joints, joint_of_vertex[first:first + count], local)
        UsdSkel.BindingAPI(prim).GetGeomBindTransformAttr().Set(Gf.Matrix4d(to_world))
    if root.dirty:
        raise SkelError(f"{args.source}: internal error: the source layer was edited in memory")
    return [(path, count) for path, _, count in slices]


def standalone(layer, data, joints, joint_of_vertex, local_t, local_q, rest):
    from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt
    import numpy as np
    stage = Usd.Stage.Open(layer)
    frames = data["frames"]
    stage.SetStartTimeCode(float(frames[0]))
    stage.SetEndTimeCode(float(frames[-1]))
    meta = data["skeleton"].get("stage") or {}
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if meta.get("up_axis") == "Z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, float(meta.get("meters_per_unit") or 1.0))
    fps = meta.get("frames_per_second")
    if fps:
        # Time codes are the cache's frame numbers: a frame per time code at its rate.
        stage.SetTimeCodesPerSecond(float(fps))
        stage.SetFramesPerSecond(float(fps))
    root = UsdSkel.Root.Define(stage, "/Rigidseg")
    stage.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/Rigidseg/Mesh")
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(data["counts"].astype(np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(data["indices"].astype(np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    # Faces as segmented: an Alembic's are wound clockwise (leftHanded), as usd-core's own
    # Alembic plugin reads them; labels and points keep their order.
    mesh.CreateOrientationAttr(UsdGeom.Tokens.leftHanded if meta.get("orientation") == "leftHanded"
                               else UsdGeom.Tokens.rightHanded)
    skel = author_skeleton(stage, Sdf.Path("/Rigidseg/Skeleton"), joints, frames, local_t, local_q, rest)
    bind(mesh.GetPrim(), skel, joints, joint_of_vertex, data["rest"])
    return mesh.GetPath()


def verify(path, mesh_path, joints, point_count):
    """Opens the written layer and checks UsdSkel binds every point of the mesh to our skeleton."""
    from pxr import Usd, UsdSkel
    stage = Usd.Stage.Open(path)
    mesh = stage.GetPrimAtPath(mesh_path)
    cache = UsdSkel.Cache()
    root = mesh.GetParent()
    while root and not root.IsPseudoRoot() and not root.IsA(UsdSkel.Root):
        root = root.GetParent()
    if not root or root.IsPseudoRoot():
        raise SkelError(f"{path}: {mesh_path} is not under a SkelRoot")
    skel_root = UsdSkel.Root(root)
    cache.Populate(skel_root, Usd.PrimDefaultPredicate)
    for binding in cache.ComputeSkelBindings(skel_root, Usd.PrimDefaultPredicate):
        skel_query = cache.GetSkelQuery(binding.GetSkeleton())
        ok, why = skel_query.GetTopology().Validate()
        if not ok:
            raise SkelError(f"{path}: invalid joint tree: {why}")
        for query in binding.GetSkinningTargets():
            if query.GetPrim().GetPath() != mesh_path:
                continue
            indices, weights = query.ComputeJointInfluences()
            if len(indices) != point_count or list(query.GetJointOrder() or joints) != list(joints):
                raise SkelError(f"{path}: {mesh_path}: the binding does not cover the {point_count} points")
            if not skel_query.GetAnimQuery():
                raise SkelError(f"{path}: the skeleton has no animation")
            return
    raise SkelError(f"{path}: {mesh_path} is not bound to the skeleton")


def write(args):
    from pxr import Sdf
    import numpy as np
    ext = os.path.splitext(args.output)[1].lower()
    if ext not in (".usda", ".usdc", ".usd"):
        raise SkelError(f"{args.output}: the layer must end in .usda, .usdc or .usd")
    if args.source is None and (args.prim or args.together):
        raise SkelError("--prim and --together need --source STAGE")
    if args.source is not None and (args.prim is None) == (not args.together):
        raise SkelError("--source needs --prim PATH or --together (one of them)")
    data = load(args.folder)
    parents, order = data["skeleton"]["parents"], data["skeleton"]["order"]
    segments = data["motion"].shape[1]
    if len(parents) != segments or sorted(order) != list(range(segments)):
        raise SkelError(f"{args.folder}/skeleton.json: the joint tree does not match {segments} segments")
    joints = joint_paths(parents, order)
    position = np.empty(segments, dtype=np.int64)
    position[np.asarray(order, dtype=np.int64)] = np.arange(segments)
    labels = data["vertex_labels"].astype(np.int64)
    # A vertex on no face (label -1) follows the root joint.
    joint_of_vertex = np.where(labels >= 0, position[np.clip(labels, 0, segments - 1)], 0)
    pivots = joint_pivots(data, segments)
    local_t, local_q = local_transforms(data["motion"], parents, order, pivots)
    # Joint order: bind transforms in skeleton space, rest transforms under the parent.
    rest = ([pivots[s] for s in order],
            [pivots[s] - (pivots[parents[s]] if parents[s] >= 0 else 0.0) for s in order])
    folder = os.path.dirname(os.path.abspath(args.output))
    temp = os.path.join(folder, f".{os.path.basename(args.output)}.tmp-{os.getpid()}{ext}")
    try:
        # Authored in place beside the output, so the source's relative path resolves.
        layer = Sdf.Layer.CreateNew(temp)
        if not layer:
            raise SkelError(f"{args.output}: could not create the layer")
        if args.together:
            meshes = over_source_together(layer, args, data, joints, joint_of_vertex, local_t, local_q, rest)
        elif args.source:
            meshes = [(over_source(layer, args, data, joints, joint_of_vertex, local_t, local_q, rest),
                       len(data["rest"]))]
        else:
            meshes = [(standalone(layer, data, joints, joint_of_vertex, local_t, local_q, rest), len(data["rest"]))]
        if not layer.Save():
            raise SkelError(f"{args.output}: could not write the layer")
        for mesh_path, count in meshes:
            verify(temp, mesh_path, joints, count)
        os.replace(temp, args.output)
    finally:
        if os.path.exists(temp):
            os.remove(temp)
    if not args.quiet:
        print(f"usd_write_skeleton.py: wrote {args.output}: {segments} joints, {len(data['frames'])} time codes"
              + (f" over {args.source}" if args.source else ""))


def main():
    parser = argparse.ArgumentParser(prog="usd_write_skeleton.py", description=__doc__.split("\n")[0])
    parser.add_argument("folder", nargs="?", help="what rigidseg motion --usd-out hands over")
    parser.add_argument("-o", "--output", help="the layer to write (.usda or .usdc)")
    parser.add_argument("--source", help="the stage to compose over (never modified)")
    parser.add_argument("--prim", help="the Mesh prim the motion is for")
    parser.add_argument("--together", action="store_true",
                        help="with --source: bind every mesh skeleton.json lists under \"members\" (segment --together)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no summary line")
    parser.add_argument("--check", action="store_true",
                        help="only check that usd-core and numpy import (motion --usd-out, before it reads frames)")
    args = parser.parse_args()
    if not args.check and (args.folder is None or args.output is None):
        parser.error("give FOLDER and -o LAYER (or --check)")
    require_usd()
    if args.check:
        return
    try:
        write(args)
    except SkelError as e:
        fail(e)
    except OSError as e:
        fail(f"{e.filename or args.output}: {e.strerror}")


if __name__ == "__main__":
    main()
