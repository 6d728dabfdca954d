"""Prints, as JSON, what a labels layer composes to for each given prim (usd-core).

    inspect_layer.py LAYER PRIM [PRIM ...]

Per prim: face and point counts of the composed mesh, each rigidseg primvar's interpolation and
values, displayColor's distinct colours, the rigidSegment subsets (validity as a partition, their
face indices), and the prim's customData["rigidseg"].
"""

import json
import sys

from pxr import Usd, UsdGeom


def primvar(api, name):
    pv = api.GetPrimvar(name)
    if not pv:
        return None
    value = pv.ComputeFlattened()
    return {"interpolation": pv.GetInterpolation(), "values": [list(v) if hasattr(v, "__len__") else v for v in value]}


def inspect(stage, path):
    prim = stage.GetPrimAtPath(path)
    mesh = UsdGeom.Mesh(prim)
    samples = mesh.GetPointsAttr().GetTimeSamples()
    time = Usd.TimeCode(samples[0]) if samples else Usd.TimeCode.Default()
    api = UsdGeom.PrimvarsAPI(prim)
    valid, reason = UsdGeom.Subset.ValidateFamily(mesh, UsdGeom.Tokens.face, "rigidSegment")
    subsets = UsdGeom.Subset.GetGeomSubsets(mesh, UsdGeom.Tokens.face, "rigidSegment")
    colours = primvar(api, "displayColor")
    return {
        "type": str(prim.GetTypeName()),
        "faces": len(mesh.GetFaceVertexCountsAttr().Get(time)),
        "points": len(mesh.GetPointsAttr().Get(time)),
        "holes": list(mesh.GetHoleIndicesAttr().Get(time) or []),
        "face": primvar(api, "rigidSegment"),
        "vertex": primvar(api, "rigidSegmentVertex"),
        "colour_interpolation": colours and colours["interpolation"],
        "colours": colours and [list(c) for c in sorted({tuple(round(x, 5) for x in c) for c in colours["values"]})],
        "colour_per_face": colours and [[round(x, 5) for x in c] for c in colours["values"]],
        "subsets_valid": bool(valid) and len(subsets) > 0,
        "subsets_reason": reason,
        "family_type": str(UsdGeom.Subset.GetFamilyType(mesh, "rigidSegment")),
        "subsets": [list(s.GetIndicesAttr().Get()) for s in subsets],
        "custom": dict(prim.GetCustomDataByKey("rigidseg") or {}),
    }


def main():
    stage = Usd.Stage.Open(sys.argv[1])
    print(json.dumps({path: inspect(stage, path) for path in sys.argv[2:]}))


if __name__ == "__main__":
    main()
