"""Bakes a UsdSkel layer with usd-core and compares the skinned points with reference points.

    bake_compare.py LAYER --prim PATH (--source STAGE [--world-of PRIM ...] | --frames P.npy)

Opens LAYER, runs UsdSkel.BakeSkinning into the session layer, then at every time code of the
skeleton's animation reads the mesh's points and compares them with the source stage's points at
the same time code (--source: the same prim in STAGE, itself baked first when it is skinned; with
--world-of, those prims of STAGE in world space one after another, as `segment --together`
reads them), or with frame i of P.npy (frames x
vertices x 3, in time code order). Prints JSON: {"times": [...], "max_error": [...]} (per time
code, the largest distance between a baked and a reference point).
"""
import argparse
import json

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("layer")
    parser.add_argument("--prim", required=True)
    parser.add_argument("--source")
    parser.add_argument("--frames")
    parser.add_argument("--world-of", action="append", default=[])
    args = parser.parse_args()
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
        prims = [src.GetPrimAtPath(p) for p in (args.world_of or [args.prim])]
        if any(p.HasAPI(UsdSkel.BindingAPI) for p in prims):
            # A skinned source: its animated points are what BakeSkinning makes of it.
            src.SetEditTarget(src.GetSessionLayer())
            if not UsdSkel.BakeSkinning(src.Traverse()):
                raise SystemExit("BakeSkinning of the source failed")
        reference = []
        for t in times:
            parts = []
            for p in prims:
                pts = np.asarray(UsdGeom.Mesh(p).GetPointsAttr().Get(Usd.TimeCode(t)), dtype=np.float64)
                if args.world_of:
                    m = np.array(UsdGeom.Xformable(p).ComputeLocalToWorldTransform(Usd.TimeCode(t)))
                    pts = pts @ m[:3, :3] + m[3, :3]
                parts.append(pts)
            reference.append(np.concatenate(parts))
    else:
        reference = list(np.load(args.frames))
    errors = []
    for t, ref in zip(times, reference):
        baked = np.asarray(points.Get(Usd.TimeCode(t)), dtype=np.float64)
        errors.append(float(np.linalg.norm(baked - np.asarray(ref, dtype=np.float64), axis=1).max()))
    print(json.dumps({"times": list(times), "max_error": errors}))


if __name__ == "__main__":
    main()
