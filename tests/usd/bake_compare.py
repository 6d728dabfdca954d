"""Bakes a UsdSkel layer with usd-core and compares the skinned points with reference points.

    bake_compare.py LAYER --prim PATH (--source STAGE | --frames P.npy)

Opens LAYER, runs UsdSkel.BakeSkinning into the session layer, then at every time code of the
skeleton's animation reads the mesh's points and compares them with the source stage's points at
the same time code (--source: the same prim in STAGE, itself baked first when it is skinned), or with frame i of P.npy (frames x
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


if __name__ == "__main__":
    main()
