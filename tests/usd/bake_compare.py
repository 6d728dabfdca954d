"""Bakes a UsdSkel layer with usd-core and compares the skinned points with reference points.

    bake_compare.py LAYER --prim PATH (--source STAGE | --frames P.npy)
    bake_compare.py LAYER --source STAGE --world-of PRIM [--world-of PRIM ...]

Opens LAYER, runs UsdSkel.BakeSkinning into the session layer, then at every time code of the
skeleton's animation reads the mesh's points and compares them with the source stage's points at
the same time code (--source: the same prim in STAGE, itself baked first when it is skinned), or with
frame i of P.npy (frames x
vertices x 3, in time code order). Prints JSON: {"times": [...], "max_error": [...]} (per time
code, the largest distance between a baked and a reference point). With --world-of (meshes
segmented together), each of those prims in LAYER and in STAGE (baked alike) is compared in
world space, through its own transforms in each, at every time code of the skeleton.
"""
import argparse
import json

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("layer")
    parser.add_argument("--prim")
    parser.add_argument("--source")
    parser.add_argument("--frames")
    parser.add_argument("--world-of", action="append", default=[])
    args = parser.parse_args()
    if args.world_of:
        return compare_world(args)
    stage = Usd.Stage.Open(args.layer)
    stage.SetEditTarget(stage.GetSessionLayer())
    mesh = stage.GetPrimAtPath(args.prim)
    binding = UsdSkel.BindingAPI(mesh)
    skel = binding.GetSkeleton()
    anim = UsdSkel.BindingAPI(skel.GetPrim()).GetAnimationSource()
    times = UsdSkel.Animation(anim).GetRotationsAttr().GetTimeSamples()
    if not UsdSkel.BakeSkinning(stage.Traverse()):
        raise SystemExit("BakeSkinning failed")
    points = UsdGeom.Mesh(mesh).GetPointsAttr()
    if args.source:
        src = Usd.Stage.Open(args.source)
        src_prim = src.GetPrimAtPath(args.prim)
        if src_prim.HasAPI(UsdSkel.BindingAPI):
            # A skinned source: its animated points are what BakeSkinning makes of it.
            src.SetEditTarget(src.GetSessionLayer())
            if not UsdSkel.BakeSkinning(src.Traverse()):
                raise SystemExit("BakeSkinning of the source failed")
        source = UsdGeom.Mesh(src_prim).GetPointsAttr()
        reference = [np.asarray(source.Get(Usd.TimeCode(t))) for t in times]
    else:
        reference = list(np.load(args.frames))
    errors = []
    for t, ref in zip(times, reference):
        baked = np.asarray(points.Get(Usd.TimeCode(t)), dtype=np.float64)
        errors.append(float(np.linalg.norm(baked - np.asarray(ref, dtype=np.float64), axis=1).max()))
    print(json.dumps({"times": list(times), "max_error": errors}))


def world_points(stage, path, t):
    prim = stage.GetPrimAtPath(path)
    pts = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(Usd.TimeCode(t)), dtype=np.float64)
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(t)))
    return pts @ m[:3, :3] + m[3, :3]


def compare_world(args):
    stages = []
    for path in (args.layer, args.source):
        stage = Usd.Stage.Open(path)
        stage.SetEditTarget(stage.GetSessionLayer())
        if not UsdSkel.BakeSkinning(stage.Traverse()):
            raise SystemExit(f"BakeSkinning of {path} failed")
        stages.append(stage)
    layer, source = stages
    skel = UsdSkel.BindingAPI(layer.GetPrimAtPath(args.world_of[0])).GetSkeleton()
    anim = UsdSkel.BindingAPI(skel.GetPrim()).GetAnimationSource()
    times = UsdSkel.Animation(anim).GetRotationsAttr().GetTimeSamples()
    errors = []
    for t in times:
        worst = 0.0
        for path in args.world_of:
            d = world_points(layer, path, t) - world_points(source, path, t)
            worst = max(worst, float(np.linalg.norm(d, axis=1).max()))
        errors.append(worst)
    print(json.dumps({"times": list(times), "max_error": errors}))


if __name__ == "__main__":
    main()
