#!/usr/bin/env python3
"""Write rigidseg labels as a USD layer that composes over the source stage.

    usd_write_labels.py OUTDIR --source STAGE --prim PATH -o LAYER [--subsets] [--reference]
    usd_write_labels.py OUTDIR --source STAGE --all-meshes -o LAYER ...
    usd_write_labels.py OUTDIR --source STAGE --together -o LAYER ...

OUTDIR is what `rigidseg segment` wrote (face_labels.npy, vertex_labels.npy, report.json; with
--all-meshes, meshes.json naming one such folder per prim; with --together, one folder whose
report.json lists under usd.members the meshes segmented together and where each one's points
and faces lie in the labels: each prim gets its own slice, the segment numbers shared across
prims, so a part crossing meshes has one number and one colour). The new layer (usda or usdc by the
extension of LAYER) sublayers STAGE, or with --reference references its root prims, and holds an
`over` per mesh, authored with the Sdf API:

    int[]     primvars:rigidSegment        uniform: one segment per face, holes and n-gons included
    int[]     primvars:rigidSegmentVertex  vertex: the segment holding most of the vertex's faces
    color3f[] primvars:displayColor        uniform: a distinct deterministic colour per segment
    customData["rigidseg"]                 version, t1, t2, segment count, source layer, frames,
                                           labels folder (both paths relative to the layer), topology
    --subsets: GeomSubset children rigidSegment_<k> (elementType face, familyName rigidSegment),
               the family typed "partition" on the mesh

The labels are refused unless they were computed for this mesh: report.json's usd.prim must be
the prim and usd.topology the fingerprint of the composed mesh's connectivity (SHA-256 of point,
face and index counts, faceVertexCounts and faceVertexIndices), so labels for another export of
the same character (other welding, other face order) cannot land on it even when the counts agree;
--no-topology-check accepts labels without a fingerprint (from an OBJ or cache run) on counts
alone. Before the layer is moved into place it is opened over the source and every length and the
fingerprint are checked against the composed mesh. The source layers are never written; nothing is
written until every check has passed.
Errors are one line on stderr, "usd_write_labels.py: error: FILE: problem", with exit status 2.
"""

import argparse
import colorsys
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from usd_common import (PIP_HINT, fail, instance_problem, layer_path_problem, one_line,  # noqa: E402,F401
                        require_usd, source_layer_problem, subset_name_problem, topology_fingerprint)

GOLDEN = 0.618033988749895


class LabelError(Exception):
    """A problem with the inputs, reported as one line naming the file."""


def import_usd():
    require_usd()


def segment_colours(count):
    """Distinct, deterministic colours: hues a golden angle apart, alternating shade."""
    out = []
    for k in range(count):
        sat, val = (0.65, 0.95) if k % 2 == 0 else (0.8, 0.75)
        out.append(colorsys.hsv_to_rgb((k * GOLDEN) % 1.0, sat, val))
    return out


def load_labels(folder, prim):
    import numpy as np
    files = {}
    for name in ("face_labels.npy", "vertex_labels.npy", "report.json"):
        path = os.path.join(folder, name)
        if not os.path.isfile(path):
            raise LabelError(f"{folder}: no {name}; run rigidseg segment first")
        files[name] = path
    try:
        faces = np.load(files["face_labels.npy"]).astype(np.int32)
        vertices = np.load(files["vertex_labels.npy"]).astype(np.int32)
    except (ValueError, OSError) as e:
        raise LabelError(f"{folder}: unreadable labels: {' '.join(str(e).split())}")
    try:
        with open(files["report.json"]) as f:
            report = json.load(f)
    except (ValueError, OSError) as e:
        raise LabelError(f"{files['report.json']}: unreadable report: {e}")
    usd = report.get("usd") if isinstance(report.get("usd"), dict) else {}
    notes = report.get("source", {}).get("notes", [])
    recorded = [usd["prim"]] if usd.get("prim") else [n[len("USD prim "):] for n in notes if n.startswith("USD prim ")]
    if prim is not None and usd.get("members"):
        raise LabelError(f"{folder}: these labels are of several meshes segmented together; write them with --together")
    if prim is not None and recorded and recorded[0] != prim:
        raise LabelError(f"{folder}: these labels are for {recorded[0]}, not {prim}")
    return faces, vertices, report


def jobs_from(args):
    """(prim, labels folder, member entry of a --together run or None) per mesh."""
    if args.together:
        _, _, report = load_labels(args.outdir, None)
        members = report.get("usd", {}).get("members") if isinstance(report.get("usd"), dict) else None
        if not isinstance(members, list) or not members:
            raise LabelError(f"{args.outdir}: report.json lists no usd.members; these labels are not from "
                             "rigidseg segment --together")
        try:
            return [(str(m["prim"]), args.outdir, {k: m[k] for k in ("first_point", "points", "first_face", "faces",
                                                                        "topology")}) for m in members]
        except (KeyError, TypeError) as e:
            raise LabelError(f"{os.path.join(args.outdir, 'report.json')}: unreadable usd.members: {e}")
    if not args.all_meshes:
        return [(args.prim, args.outdir, None)]
    index = os.path.join(args.outdir, "meshes.json")
    try:
        with open(index) as f:
            meshes = json.load(f)["meshes"]
        return [(m["prim"], os.path.join(args.outdir, m["dir"]), None) for m in meshes]
    except FileNotFoundError:
        raise LabelError(f"{args.outdir}: no meshes.json; run rigidseg segment --all-meshes first")
    except (ValueError, KeyError, TypeError, OSError) as e:
        raise LabelError(f"{index}: unreadable mesh index: {e}")


def frames_text(report):
    runs = report.get("source", {}).get("frames", [])
    parts = [f"{r['first']:g}-{r['last']:g}" + (f" step {r['step']:g}" if r["count"] > 1 and r["step"] != 1 else "")
             if r["count"] > 1 else f"{r['first']:g}" for r in runs]
    return ", ".join(parts)


def asset_path(target, layer_path):
    """`target` relative to the layer's folder, anchored with ./ so it resolves next to the layer."""
    rel = os.path.relpath(os.path.abspath(target), os.path.dirname(os.path.abspath(layer_path)))
    rel = rel.replace(os.sep, "/")
    return rel if rel.startswith("../") else "./" + rel


class Mesh:
    """One mesh's composed facts (from the source) and labels (from OUTDIR)."""

    def __init__(self, stage, source, prim_path, folder, record, args, member=None):
        from pxr import UsdGeom
        prim = stage.GetPrimAtPath(prim_path)
        if not prim or not prim.IsA(UsdGeom.Mesh):
            what = "no prim" if not prim else f"a {prim.GetTypeName() or 'typeless prim'}, not a Mesh,"
            raise LabelError(f"{source}: {what} at {prim_path}")
        problem = instance_problem(source, prim) or (args.subsets and subset_name_problem(prim, args.family))
        if problem:
            raise LabelError(problem)
        # `record`: where the labels live once committed (what customData names).
        self.path, self.folder, self.record = prim_path, folder, record
        self.faces, self.vertices, self.report = load_labels(folder, None if member else prim_path)
        usd = self.report.get("usd") if isinstance(self.report.get("usd"), dict) else {}
        self.recorded_topology = usd.get("topology")
        # Colours and subset names follow the labels' numbers, shared by every mesh of a run.
        self.colour_count = int(self.faces.max()) + 1 if len(self.faces) else 0
        if member:
            self.faces, self.vertices = slice_member(folder, prim_path, self.faces, self.vertices, member)
            self.recorded_topology = member["topology"]
        self.present = sorted(set(self.faces.tolist()))
        self.segments = len(self.present)
        self.face_count, self.point_count, self.topology = composed_topology(UsdGeom.Mesh(prim))
        check_lengths(source, prim_path, self, self.face_count, self.point_count)
        if self.recorded_topology is None and not args.no_topology_check:
            raise LabelError(f"{folder}: report.json records no topology fingerprint (usd.topology), so these "
                             f"labels cannot be checked against {prim_path}; re-run rigidseg segment on the stage, "
                             f"or pass --no-topology-check to trust the counts alone")
        check_topology(source, prim_path, self, self.topology)


def slice_member(folder, prim_path, faces, vertices, member):
    """One mesh's labels out of a --together run's."""
    try:
        f0, fn, v0, vn = (int(member[k]) for k in ("first_face", "faces", "first_point", "points"))
    except (TypeError, ValueError) as e:
        raise LabelError(f"{folder}: report.json: unreadable usd.members entry of {prim_path}: {e}")
    if min(f0, fn, v0, vn) < 0 or f0 + fn > len(faces) or v0 + vn > len(vertices):
        raise LabelError(f"{folder}: report.json places {prim_path} at faces {f0}..{f0 + fn} and points "
                         f"{v0}..{v0 + vn}, outside the {len(faces)} faces and {len(vertices)} points labelled")
    return faces[f0:f0 + fn], vertices[v0:v0 + vn]


def composed_topology(mesh):
    """Faces, points and topology fingerprint of the composed mesh, at its first points sample
    (or its default)."""
    from pxr import Usd
    points = mesh.GetPointsAttr()
    samples = points.GetTimeSamples()
    time = Usd.TimeCode(samples[0]) if samples else Usd.TimeCode.Default()
    counts = mesh.GetFaceVertexCountsAttr().Get(time)
    indices = mesh.GetFaceVertexIndicesAttr().Get(time)
    value = points.Get(time)
    counts = [] if counts is None else counts
    indices = [] if indices is None else indices
    point_count = len(value) if value is not None else 0
    return len(counts), point_count, topology_fingerprint(point_count, counts, indices)


def check_topology(where, prim_path, labels, topology):
    recorded = labels.recorded_topology
    if recorded is not None and recorded != topology:
        raise LabelError(f"{where}: {prim_path}: the labels in {labels.folder} were computed for other "
                         f"connectivity (same counts, other faces: topology {topology[:19]}... here, "
                         f"{str(recorded)[:19]}... in report.json); they are for another export of this mesh")


def check_lengths(where, prim_path, labels, face_count, point_count):
    if len(labels.faces) != face_count:
        raise LabelError(f"{where}: {prim_path} has {face_count} faces but {labels.folder} labels "
                         f"{len(labels.faces)}; the labels are for another mesh")
    if len(labels.vertices) != point_count:
        raise LabelError(f"{where}: {prim_path} has {point_count} points but {labels.folder} labels "
                         f"{len(labels.vertices)} vertices; the labels are for another mesh")
    if len(labels.faces) and labels.faces.min() < 0:
        raise LabelError(f"{labels.folder}: face_labels.npy holds a negative label")


def author(layer, stage, source, meshes, args):
    """The labels layer's contents, with the Sdf API only."""
    from pxr import Gf, Sdf, Vt
    root = stage.GetRootLayer()
    for key in ("upAxis", "metersPerUnit", "timeCodesPerSecond", "framesPerSecond", "startTimeCode", "endTimeCode"):
        # Time metadata matters: a sublayer whose timeCodesPerSecond differs would be rescaled.
        if root.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, root.pseudoRoot.GetInfo(key))
    source_asset = asset_path(source, args.output)
    if args.reference:
        for root_name in sorted({m.path.split("/")[1] for m in meshes}):
            spec = Sdf.CreatePrimInLayer(layer, "/" + root_name)
            spec.specifier = Sdf.SpecifierDef
            spec.referenceList.Prepend(Sdf.Reference(source_asset, Sdf.Path("/" + root_name)))
    else:
        layer.subLayerPaths.append(source_asset)
    if stage.GetDefaultPrim():
        layer.defaultPrim = stage.GetDefaultPrim().GetName()

    for m in meshes:
        spec = Sdf.CreatePrimInLayer(layer, m.path)
        face_attr = Sdf.AttributeSpec(spec, f"primvars:{args.face_primvar}", Sdf.ValueTypeNames.IntArray)
        face_attr.default = Vt.IntArray.FromNumpy(m.faces)
        face_attr.SetInfo("interpolation", "uniform")
        vertex_attr = Sdf.AttributeSpec(spec, f"primvars:{args.vertex_primvar}", Sdf.ValueTypeNames.IntArray)
        vertex_attr.default = Vt.IntArray.FromNumpy(m.vertices)
        vertex_attr.SetInfo("interpolation", "vertex")
        names = [args.face_primvar, args.vertex_primvar]
        if not args.no_display_color:
            colours = segment_colours(m.colour_count)
            colour_attr = Sdf.AttributeSpec(spec, "primvars:displayColor", Sdf.ValueTypeNames.Color3fArray)
            colour_attr.default = Vt.Vec3fArray([Gf.Vec3f(*colours[k]) for k in m.faces.tolist()])
            colour_attr.SetInfo("interpolation", "uniform")
            names.append("displayColor")
        src_prim = stage.GetPrimAtPath(m.path)
        for name in names:
            # An indexed primvar in the source would re-map our values: block its indices.
            if src_prim.GetAttribute(f"primvars:{name}:indices").HasAuthoredValue():
                block = Sdf.AttributeSpec(spec, f"primvars:{name}:indices", Sdf.ValueTypeNames.IntArray)
                block.default = Sdf.ValueBlock()
        report = m.report
        spec.customData = {"rigidseg": {
            "version": str(report.get("rigidseg_version", "")),
            "t1": float(report.get("t1", 0.0)),
            "t2": float(report.get("t2", 0.0)),
            "segments": int(m.segments),
            "sourceLayer": source_asset,
            "frames": frames_text(report),
            "framesRead": int(report.get("source", {}).get("frames_read", 0)),
            "labels": asset_path(m.record, args.output),
            "topology": m.topology,
        }}
        if args.subsets:
            author_subsets(spec, src_prim, m, args.family)


def author_subsets(spec, src_prim, m, family):
    from pxr import Sdf, Vt
    import numpy as np
    for k in m.present:
        name = f"{family}_{k}"
        if src_prim.GetChild(name):
            raise LabelError(f"{m.path}/{name} already exists in the source (is a labels layer with "
                             "subsets already composed into it?); write the subsets under another "
                             "family with --family NAME")
        child = Sdf.PrimSpec(spec, name, Sdf.SpecifierDef, "GeomSubset")
        for attr_name, value in (("elementType", "face"), ("familyName", family)):
            a = Sdf.AttributeSpec(child, attr_name, Sdf.ValueTypeNames.Token, Sdf.VariabilityUniform)
            a.default = value
        indices = Sdf.AttributeSpec(child, "indices", Sdf.ValueTypeNames.IntArray)
        indices.default = Vt.IntArray.FromNumpy(np.flatnonzero(m.faces == k).astype(np.int32))
    family_type = Sdf.AttributeSpec(spec, f"subsetFamily:{family}:familyType", Sdf.ValueTypeNames.Token,
                                    Sdf.VariabilityUniform)
    family_type.default = "partition"


def verify(path, meshes, args):
    """Opens the written layer over the source and checks what composed."""
    import numpy as np
    from pxr import Usd, UsdGeom
    stage = Usd.Stage.Open(path)
    for m in meshes:
        prim = stage.GetPrimAtPath(m.path)
        if not prim or not prim.IsA(UsdGeom.Mesh):
            raise LabelError(f"{args.output}: {m.path} does not compose as a Mesh over the source")
        mesh = UsdGeom.Mesh(prim)
        faces, points, topology = composed_topology(mesh)
        check_lengths(args.output, m.path, m, faces, points)
        check_topology(args.output, m.path, m, topology)
        api = UsdGeom.PrimvarsAPI(prim)
        expect = [(args.face_primvar, "uniform", faces, m.faces), (args.vertex_primvar, "vertex", points, m.vertices)]
        if not args.no_display_color:
            expect.append(("displayColor", "uniform", faces, None))
        for name, interpolation, length, values in expect:
            pv = api.GetPrimvar(name)
            value = pv.ComputeFlattened() if pv else None
            if value is None or pv.GetInterpolation() != interpolation or len(value) != length:
                raise LabelError(f"{args.output}: primvars:{name} on {m.path} did not compose as {length} "
                                 f"{interpolation} values")
            if values is not None and not np.array_equal(np.asarray(value), values):
                raise LabelError(f"{args.output}: primvars:{name} on {m.path} composes to other values")
        if args.subsets:
            valid, why = UsdGeom.Subset.ValidateFamily(mesh, UsdGeom.Tokens.face, args.family)
            subsets = UsdGeom.Subset.GetGeomSubsets(mesh, UsdGeom.Tokens.face, args.family)
            if not valid or len(subsets) != m.segments:
                raise LabelError(f"{args.output}: the {args.family} subsets on {m.path} are not a partition: {why}")


def write(args):
    from pxr import Sdf, Tf, Usd
    source = args.source
    if not os.path.isfile(source):
        raise LabelError(f"{source}: no such file")
    ext = os.path.splitext(args.output)[1].lower()
    problem = layer_path_problem(args.output)
    if problem:
        raise LabelError(problem)
    try:
        stage = Usd.Stage.Open(source)
    except Tf.ErrorException as e:
        raise LabelError(f"{source}: cannot open the stage: {one_line(e)}")
    problem = source_layer_problem(stage, args.output)
    if problem:
        raise LabelError(problem)
    for name in (args.face_primvar, args.vertex_primvar, args.family):
        if not Sdf.Path.IsValidIdentifier(name):
            raise LabelError(f"{name!r}: not a valid USD identifier for a primvar or family name")
    record_root = args.labels_dir or args.outdir
    meshes = [Mesh(stage, source, prim, folder, os.path.join(record_root, os.path.relpath(folder, args.outdir)), args,
                   member) for prim, folder, member in jobs_from(args)]
    layer = Sdf.Layer.CreateAnonymous("rigidseg" + ext)
    author(layer, stage, source, meshes, args)
    if stage.GetRootLayer().dirty:
        raise LabelError(f"{source}: internal error: the source layer was edited in memory")

    folder = os.path.dirname(os.path.abspath(args.output))
    temp = os.path.join(folder, f".{os.path.basename(args.output)}.tmp-{os.getpid()}{ext}")
    try:
        try:
            exported = layer.Export(temp)
        except Tf.ErrorException as e:
            raise LabelError(f"{args.output}: could not write the layer: {usd_reason(e)}")
        if not exported:
            raise LabelError(f"{args.output}: could not write the layer")
        verify(temp, meshes, args)
        os.replace(temp, args.output)
    finally:
        if os.path.exists(temp):
            os.remove(temp)
    total = len(set().union(*(m.present for m in meshes))) if args.together else sum(m.segments for m in meshes)
    if not args.quiet:
        print(f"usd_write_labels.py: wrote {args.output}: {len(meshes)} mesh(es), {total} segments over {source}")


def usd_reason(error):
    """The last of usd-core's 'Error in ...' messages, without its C++ location."""
    text = one_line(error)
    return text.rsplit(" : ", 1)[-1].strip("'") if " : " in text else text


def main():
    parser = argparse.ArgumentParser(prog="usd_write_labels.py", description=__doc__.split("\n")[0])
    parser.add_argument("outdir", help="what rigidseg segment wrote")
    parser.add_argument("--source", required=True, help="the stage the labels belong to (never modified)")
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--prim", help="the Mesh prim the labels are for")
    which.add_argument("--all-meshes", action="store_true", help="every mesh listed in OUTDIR/meshes.json")
    which.add_argument("--together", action="store_true",
                       help="every mesh listed in OUTDIR/report.json's usd.members (rigidseg segment --together)")
    parser.add_argument("-o", "--output", required=True, help="the layer to write (.usda or .usdc)")
    parser.add_argument("--reference", action="store_true", help="reference the source's root prims instead of sublayering it")
    parser.add_argument("--subsets", action="store_true", help="a GeomSubset per segment (a partition family)")
    parser.add_argument("--face-primvar", default="rigidSegment")
    parser.add_argument("--vertex-primvar", default="rigidSegmentVertex")
    parser.add_argument("--family", default="rigidSegment", help="subset family name (and subset name prefix)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no summary line")
    parser.add_argument("--no-display-color", action="store_true", help="leave primvars:displayColor alone")
    parser.add_argument("--labels-dir", help="the folder customData records as holding the labels (default: OUTDIR)")
    parser.add_argument("--no-topology-check", action="store_true",
                        help="accept labels whose report.json has no topology fingerprint (checked by counts only)")
    args = parser.parse_args()
    import_usd()
    try:
        write(args)
    except LabelError as e:
        fail(e)
    except OSError as e:
        fail(f"{e.filename or args.output}: {e.strerror}")


if __name__ == "__main__":
    main()
