#!/usr/bin/env python3
"""Stream an animated USD mesh as a rigidseg dump: topology once, then the points of every sample.

    usd_dump.py STAGE --prim PATH [--frames A-B] [-o FILE|-] [--check-layer LAYER [--subsets]]
    usd_dump.py STAGE --all-meshes [--frames A-B] [-o FILE|-] [--check-layer LAYER [--subsets]]
    usd_dump.py STAGE --together [--frames A-B] [-o FILE|-] [--check-layer LAYER [--subsets]]

Reads one time sample at a time, so memory stays at a few frames whatever the length of the shot.
A mesh skinned with UsdSkel is baked with UsdSkel.BakeSkinning into the stage's anonymous session
layer, a chunk of time codes at a time; the source layers are never written.

The stream (every number little-endian), one record per mesh, records back to back:

    8 bytes   magic b"RSEGDUMP"
    u32       version (2; version 1 is the same without flag bits 1 and 2)
    u32       flags: bit 0 set when the dump came from --all-meshes, bit 1 when a rest pose follows
                the hole indices, bit 2 when the mesh's own Z axis points up in the stage, bit 3 when
                its X axis does (else its Y axis: the stage's upAxis through the inverse of the
                mesh's local-to-world rotation, so a Z-up mesh under a parent turned Y-up is drawn
                upright), bit 4 when the record holds several meshes together (--together)
    u32, u32  index of this mesh, number of meshes in the stream
    u32, ...  prim path: byte length, then UTF-8 bytes
    u64 x 5   vertex count V, face count F, face-vertex index count I, hole count H, frame count N
    f64 x N   time codes of the frames, ascending
    i32 x F   faceVertexCounts
    i32 x I   faceVertexIndices
    i32 x H   holeIndices
    with flag bit 4: u32 member count M, then per member its prim path (u32 byte length, UTF-8
              bytes), u64 vertex count and u64 face count; the members' vertices and faces follow
              one another in this order
    f32 x 3V  with flag bit 1: the rest pose (xyz per vertex)
    N times:  f64 time code, then f32 x 3V points (xyz per vertex)

The rest pose of a mesh skinned with UsdSkel is its bind pose: the points as authored, under
identity skinning transforms, in the space the baked frames are in. A character's clip often
leaves some joints where they are (a game character's legs while it looks around); the bind
pose, like the rest OBJ given with OBJ poses, still shows them as parts. --no-bind-pose leaves
it out (rigidseg then takes the first frame as the rest pose, as it does for baked points).

--together streams every mesh that moves (skinned, with animated points, or moved by animated
transforms, as a robot's rigid pieces under its joints) as one record: one character whose parts
may cross meshes (a visor goes with the head). Points are in world space; the frames are the
union of the meshes' time samples (a mesh between its own samples is interpolated as USD does);
the rest pose is the bind pose when every mesh is skinned, else rigidseg takes the first frame.
The members are listed in the header so usd_write_labels.py can split the labels back per prim.

--all-meshes leaves out meshes whose points (or skeleton) have no time samples, and meshes whose
faces or point count change over time (it reads their points once before streaming them), and
says so, one line each on stderr: "usd_dump.py: skipped PRIM: why" (none is printed when no mesh
is left: the error says why). --check-layer (rigidseg segment --usd-out) checks, before a byte
is written, that the labels layer can be written there over this stage: a .usda/.usdc/.usd name
in a writable folder, not one of the stage's layers, and with --subsets no child of a mesh
already named like a subset (rigidSegment_<k>).

Errors are one line on stderr, "usd_dump.py: error: FILE: problem", with exit status 2. With -o FILE
a regular file is written under a temporary name and renamed when complete; a device or pipe
is written in place.
"""

import argparse
import os
import struct
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from usd_common import (PIP_HINT, fail, instance_problem, layer_path_problem, one_line,  # noqa: E402,F401
                        require_usd, source_layer_problem, subset_name_problem)

MAGIC = b"RSEGDUMP"
VERSION = 2
FLAG_ALL_MESHES = 1
FLAG_REST = 2
FLAG_Z_UP = 4
FLAG_X_UP = 8
FLAG_TOGETHER = 16
# Time codes baked per UsdSkel.BakeSkinning call: bounds the baked points held in memory.
SKEL_CHUNK = 32


class DumpError(Exception):
    """A problem with the input, reported as one line naming the file."""


class Unusable(DumpError):
    """A mesh that cannot be segmented (not animated, or its faces or point count change):
    --all-meshes skips it and lists `why`."""

    def __init__(self, message, why):
        super().__init__(message)
        self.why = why


def import_usd():
    require_usd()


def parse_frames(text):
    """START-END, inclusive; either may be negative or fractional (e.g. -5--1)."""
    for i in range(1, len(text)):
        if text[i] == "-":
            try:
                a, b = float(text[:i]), float(text[i + 1:])
            except ValueError:
                break
            if a <= b:
                return a, b
            break
    fail(f"--frames {text!r}: expected START-END, e.g. 1-100")


def open_stage(path):
    from pxr import Tf, Usd
    if not os.path.exists(path):
        raise DumpError(f"{path}: no such file")
    try:
        stage = Usd.Stage.Open(path)
    except Tf.ErrorException as e:
        raise DumpError(f"{path}: cannot open the stage: {one_line(e)}")
    if stage is None:
        raise DumpError(f"{path}: cannot open the stage")
    return stage


def mesh_paths(stage, limit=None):
    from pxr import Usd, UsdGeom
    found = []
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Mesh):
            found.append(str(prim.GetPath()))
            if limit and len(found) >= limit:
                break
    return found


def some_meshes(stage):
    paths = mesh_paths(stage, 6)
    if not paths:
        return "the stage holds no Mesh prims"
    more = ", ..." if len(paths) > 5 else ""
    return "meshes in the stage: " + ", ".join(paths[:5]) + more


def find_mesh(stage, name, path):
    from pxr import Sdf, UsdGeom
    if not Sdf.Path.IsValidPathString(path) or not Sdf.Path(path).IsAbsolutePath():
        raise DumpError(f"{name}: --prim {path!r} is not an absolute prim path like /World/Body")
    prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsValid():
        raise DumpError(f"{name}: no prim at {path}; {some_meshes(stage)}")
    if not prim.IsA(UsdGeom.Mesh):
        kind = prim.GetTypeName() or "typeless prim"
        raise DumpError(f"{name}: {path} is a {kind}, not a Mesh; {some_meshes(stage)}")
    return prim


class Skinning:
    """A mesh deformed by UsdSkel: the SkelRoot to bake, the time codes that drive it, and the
    queries that skin it (for its bind pose)."""

    def __init__(self, root, times, skel_query, skinning_query):
        self.root = root
        self.times = times
        self.skel_query = skel_query
        self.skinning_query = skinning_query


def skinning_of(prim):
    """The Skinning of a mesh bound to an animated skeleton, else None."""
    from pxr import Usd, UsdGeom, UsdSkel
    root = UsdSkel.Root.Find(prim)
    if not root:
        return None
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
        if not any(q.GetPrim() == prim for q in binding.GetSkinningTargets()):
            continue
        skel_query = cache.GetSkelQuery(binding.GetSkeleton())
        skinning_query = next(q for q in binding.GetSkinningTargets() if q.GetPrim() == prim)
        times = set()
        anim = skel_query.GetAnimQuery()
        if anim:
            times.update(anim.GetJointTransformTimeSamples())
            times.update(anim.GetBlendShapeWeightTimeSamples())
        # Moving the skeleton (or anything above it inside the root) also moves the skin.
        p = binding.GetSkeleton().GetPrim()
        while p and p != root.GetPrim().GetParent():
            times.update(UsdGeom.Xformable(p).GetTimeSamples() if p.IsA(UsdGeom.Xformable) else [])
            p = p.GetParent()
        return Skinning(root, sorted(times), skel_query, skinning_query)
    return None


def select_times(name, times, frames):
    """The time codes within --frames; a range outside the samples is an error."""
    if frames is None:
        return list(times)
    a, b = frames
    eps = 1e-6
    if a < times[0] - eps or b > times[-1] + eps:
        raise DumpError(f"{name}: frames {a:g}-{b:g} lie outside the samples, which run {times[0]:g}-{times[-1]:g}")
    chosen = [t for t in times if a - eps <= t <= b + eps]
    if not chosen:
        raise DumpError(f"{name}: no time samples within frames {a:g}-{b:g}")
    return chosen


# The same face counts with other indices: most often a triangulated export that splits each quad
# along its shorter diagonal, which flips as the mesh moves (Blender's default quad_method).
TRIANGULATED_HINT = ("; if it was exported triangulated, the quads' diagonals flip between frames: export "
                     "without triangulation (rigidseg reads quads and n-gons), or split them the same way "
                     "in every frame, e.g. bpy.ops.wm.usd_export(..., triangulate_meshes=True, quad_method='FIXED')")


class MeshJob:
    """One mesh to stream: its topology (read at the first frame) and the time codes to read."""

    def __init__(self, stage, name, prim, frames, bind_pose=True, check_points=False, world=False):
        """`world` (--together): the mesh counts as animated when its transforms are, and its
        time codes are left whole (the record's are the union over the meshes, then selected)."""
        from pxr import Usd, UsdGeom
        self.stage, self.name, self.prim = stage, name, prim
        self.path = str(prim.GetPath())
        self.mesh = UsdGeom.Mesh(prim)
        self.skin = skinning_of(prim)
        points = self.mesh.GetPointsAttr()
        times = self.skin.times if self.skin else points.GetTimeSamples()
        if world:
            times = sorted(set(times) | transform_time_samples(prim))
        if len(times) < 2:
            what = "its skeleton animation has" if self.skin else "its points have"
            count = "no time samples" if not times else "a single time sample"
            # A mesh moved only by its transforms (a robot's piece under an animated joint Xform)
            # moves rigidly: it is one part as it is, nothing to segment.
            moved = "" if self.skin or world else moved_by_transforms(prim)
            if world:
                what = what.replace(" has", "").replace(" have", "") + " and its transforms have"
            raise Unusable(f"{name}: {self.path} is not animated: {what} {count}{moved}",
                           f"not animated ({what} {count}{moved})")
        self.times = list(times) if world else select_times(f"{name}: {self.path}", times, frames)
        first = Usd.TimeCode(self.times[0])
        self.counts = self._array(self.mesh.GetFaceVertexCountsAttr(), first, "faceVertexCounts")
        self.indices = self._array(self.mesh.GetFaceVertexIndicesAttr(), first, "faceVertexIndices")
        self.holes = self._array(self.mesh.GetHoleIndicesAttr(), first, "holeIndices", required=False)
        self._check_topology()
        if check_points:
            self._check_point_counts()
        self.rest = self._bind_pose(first) if self.skin and bind_pose else None

    def _bind_pose(self, time):
        """The skinned mesh at its bind pose, as float32 xyz rows: identity skinning transforms
        (the points in skel space), then skel space to the mesh's own, as UsdSkel.BakeSkinning
        writes the frames (at the first time code: the rest pose is one pose)."""
        import numpy as np
        from pxr import Gf, UsdGeom, Vt
        points = self.mesh.GetPointsAttr().Get(time)
        if points is None:
            raise DumpError(f"{self.name}: {self.path} has no points for its bind pose")
        query = self.skin.skinning_query
        if not query.HasJointInfluences():
            # Blend shapes alone: at rest their weights are zero and the points are as authored.
            return np.asarray(points, dtype="<f4").reshape(-1, 3)
        xforms = self.skin.skel_query.ComputeSkinningTransforms(time)
        if xforms is None or not query.ComputeSkinnedPoints(
                Vt.Matrix4dArray([Gf.Matrix4d(1)] * len(xforms)), points, time):
            raise DumpError(f"{self.name}: {self.path}: UsdSkel cannot skin this mesh (its joint influences or "
                            "its skeleton's bind transforms are malformed; usd-core's warnings above say which)")
        cache = UsdGeom.XformCache(time)
        to_mesh = (cache.GetLocalToWorldTransform(self.skin.skel_query.GetPrim())
                   * cache.GetLocalToWorldTransform(self.prim).GetInverse())
        m = np.array(to_mesh, dtype=np.float64)
        skel = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return (skel @ m[:3, :3] + m[3, :3]).astype("<f4")

    def _array(self, attr, time, what, required=True):
        import numpy as np
        value = attr.Get(time)
        if value is None:
            if required:
                raise DumpError(f"{self.name}: {self.path} has no {what}")
            return np.zeros(0, dtype="<i4")
        return np.asarray(value, dtype="<i4")

    def _check_topology(self):
        """Refuses topology that changes over the frames, before a byte is written."""
        import numpy as np
        from pxr import Usd
        attrs = [("faceVertexCounts", self.mesh.GetFaceVertexCountsAttr(), self.counts),
                 ("faceVertexIndices", self.mesh.GetFaceVertexIndicesAttr(), self.indices),
                 ("holeIndices", self.mesh.GetHoleIndicesAttr(), self.holes)]
        lo, hi = self.times[0], self.times[-1]
        for what, attr, first in attrs:
            for t in attr.GetTimeSamples():
                if lo <= t <= hi:
                    value = attr.Get(Usd.TimeCode(t))
                    value = np.zeros(0, "<i4") if value is None else np.asarray(value, dtype="<i4")
                    if not np.array_equal(value, first):
                        change = f"topology changes over time ({what} at time {t:g} differs from time {lo:g})"
                        raise Unusable(f"{self.name}: {self.path}: {change}; rigidseg needs one connectivity for all "
                                       "frames" + (TRIANGULATED_HINT if what == "faceVertexIndices" else ""), change)
        if len(self.counts) == 0:
            raise DumpError(f"{self.name}: {self.path} has no faces")
        if int(self.counts.sum()) != len(self.indices):
            raise DumpError(f"{self.name}: {self.path}: faceVertexCounts sum to {int(self.counts.sum())} "
                            f"but faceVertexIndices holds {len(self.indices)}")

    def _check_point_counts(self):
        """Refuses points whose count changes over the frames, before a byte is written (--all-meshes:
        once a mesh's record has started, the stream cannot skip it). Reads every time sample of the
        points once more; a skinned mesh's points are seldom time-sampled, and its bake keeps their count."""
        from pxr import Usd
        attr = self.mesh.GetPointsAttr()
        lo, hi = self.times[0], self.times[-1]
        first = None
        for t in attr.GetTimeSamples() if self.skin else self.times:
            if not lo <= t <= hi:
                continue
            value = attr.Get(Usd.TimeCode(t))
            count = 0 if value is None else len(value)
            if first is None:
                first = (t, count)
            elif count != first[1]:
                change = (f"topology changes over time ({count} points at time {t:g}, "
                          f"{first[1]} at time {first[0]:g})")
                raise Unusable(f"{self.name}: {self.path}: {change}; rigidseg needs one connectivity for all frames",
                               change)

    def frames(self):
        """(time code, float32 points) per frame, baking skinning chunk by chunk."""
        if self.skin is None:
            yield from self._read(self.times)
            return
        from pxr import Gf, UsdSkel
        session = self.stage.GetSessionLayer()
        self.stage.SetEditTarget(session)
        for start in range(0, len(self.times), SKEL_CHUNK):
            chunk = self.times[start:start + SKEL_CHUNK]
            session.Clear()  # also undoes the SkelRoot-to-Xform change of the previous bake
            if not UsdSkel.BakeSkinning(self.skin.root, Gf.Interval(chunk[0], chunk[-1])):
                raise DumpError(f"{self.name}: {self.path}: UsdSkel.BakeSkinning failed")
            yield from self._read(chunk)
        session.Clear()

    def _read(self, times):
        import numpy as np
        from pxr import Usd
        attr = self.mesh.GetPointsAttr()
        vertex_count = None
        for t in times:
            value = attr.Get(Usd.TimeCode(t))
            if value is None:
                raise DumpError(f"{self.name}: {self.path} has no points at time {t:g}")
            points = np.asarray(value, dtype="<f4")
            if vertex_count is None:
                vertex_count = self.vertex_count = len(points)
                self._check_indices()
            elif len(points) != vertex_count:
                raise DumpError(f"{self.name}: {self.path}: topology changes over time ({len(points)} points at time "
                                f"{t:g}, {vertex_count} at time {times[0]:g})")
            yield t, points

    def _check_indices(self):
        if len(self.indices) and (self.indices.min() < 0 or self.indices.max() >= self.vertex_count):
            raise DumpError(f"{self.name}: {self.path}: faceVertexIndices reach vertex {int(self.indices.max())} "
                            f"but there are {self.vertex_count} points")


def write_mesh(out, job, index, count, flags):
    """Writes one mesh record; the vertex count comes from the first frame, read before the header."""
    frames = job.frames()
    first = next(frames)
    if job.rest is not None:
        # rigidseg checks the rest pose's values as it checks every frame's.
        if len(job.rest) != job.vertex_count:
            raise DumpError(f"{job.name}: {job.path}: the bind pose has {len(job.rest)} points but the frames "
                            f"have {job.vertex_count}")
        flags |= FLAG_REST
    path = job.path.encode("utf-8")
    head = [MAGIC, struct.pack("<IIII", VERSION, flags, index, count), struct.pack("<I", len(path)), path,
            struct.pack("<5Q", job.vertex_count, len(job.counts), len(job.indices), len(job.holes), len(job.times)),
            struct.pack(f"<{len(job.times)}d", *job.times)]
    for part in head:
        out.write(part)
    for array in (job.counts, job.indices, job.holes):
        out.write(array.tobytes())
    if flags & FLAG_TOGETHER:
        out.write(struct.pack("<I", len(job.members)))
        for m in job.members:
            member = m.path.encode("utf-8")
            out.write(struct.pack("<I", len(member)) + member + struct.pack("<2Q", m.vertex_count, len(m.counts)))
    if job.rest is not None:
        out.write(job.rest.tobytes())
    for t, points in _chain([first], frames):
        out.write(struct.pack("<d", t))
        out.write(points.tobytes())


def _chain(head, rest):
    yield from head
    yield from rest


def animated_meshes(stage, name, frames, bind_pose=True, check_points=True, report=True, world=False):
    """Every Mesh with animated points (or an animated skeleton; with `world`, also animated
    transforms), in traversal order; with check_points, not those whose point count changes
    (listing skips that read). With report, each mesh left out is named on stderr (a listing
    does not: rigidseg asks for it to find the only animated mesh, and a failure must stay one
    line)."""
    jobs, skipped = [], []
    for path in mesh_paths(stage):
        try:
            jobs.append(MeshJob(stage, name, stage.GetPrimAtPath(path), frames, bind_pose, check_points, world))
        except Unusable as e:
            # One mesh that is not animated, or whose faces or point count change, does not stop
            # the others.
            skipped.append((path, e.why))
    if not jobs:
        changing = [f"{p}: {why}" for p, why in skipped if not why.startswith("not animated")]
        if changing:
            raise DumpError(f"{name}: no mesh left to segment: {'; '.join(changing)}"
                            + (f"; {len(skipped) - len(changing)} not animated" if len(changing) < len(skipped) else ""))
        raise DumpError(f"{name}: no animated Mesh in the stage ({some_meshes(stage)})")
    for path, why in skipped if report else []:
        sys.stderr.write(f"usd_dump.py: skipped {path}: {why}\n")
    for note in shared_skeleton_notes(jobs) if report and not world else []:
        sys.stderr.write(f"usd_dump.py: note: {note}\n")
    return jobs


def transform_time_samples(prim):
    """The time samples of the transforms of the prim and every prim above it."""
    from pxr import UsdGeom
    times = set()
    while prim and prim.IsValid() and not prim.IsPseudoRoot():
        if prim.IsA(UsdGeom.Xformable):
            times.update(UsdGeom.Xformable(prim).GetTimeSamples())
        prim = prim.GetParent()
    return times


class TogetherJob:
    """Every moving mesh of the stage as one record (--together): topology concatenated in
    traversal order, points in world space at the union of the meshes' time codes."""

    def __init__(self, stage, name, members, frames, bind_pose=True):
        import numpy as np
        from pxr import Sdf, Usd
        self.stage, self.name, self.members = stage, name, members
        paths = [Sdf.Path(m.path) for m in members]
        common = paths[0]
        for p in paths[1:]:
            common = common.GetCommonPrefix(p)
        self.path = str(common) if len(members) > 1 else members[0].path
        self.prim = stage.GetPrimAtPath(self.path)
        times = sorted(set().union(*(m.times for m in members)))
        if len(times) < 2:
            raise DumpError(f"{name}: the meshes move at a single time code ({times[0]:g})")
        self.times = select_times(f"{name}: {self.path}", times, frames)
        first = Usd.TimeCode(self.times[0])
        for m in members:
            value = m.mesh.GetPointsAttr().Get(first)
            m.vertex_count = 0 if value is None else len(value)
            if m.vertex_count == 0:
                raise DumpError(f"{name}: {m.path} has no points at time {self.times[0]:g}")
            m._check_indices()
        self.vertex_count = sum(m.vertex_count for m in members)
        vertex_starts = np.cumsum([0] + [m.vertex_count for m in members])
        face_starts = np.cumsum([0] + [len(m.counts) for m in members])
        self.counts = np.concatenate([m.counts for m in members]).astype("<i4")
        self.indices = np.concatenate([m.indices + v for m, v in zip(members, vertex_starts)]).astype("<i4")
        self.holes = np.concatenate([m.holes + f for m, f in zip(members, face_starts)]).astype("<i4")
        roots = {}
        for m in members:
            if m.skin:
                roots.setdefault(str(m.skin.root.GetPath()), m.skin.root)
        self.roots = list(roots.values())
        # A bind pose is one pose of every mesh only when every mesh is skinned; a rigid piece
        # has none, so then the first frame is the rest pose.
        self.rest = None
        if bind_pose and all(m.skin for m in members):
            self.rest = np.concatenate([to_world(m._bind_pose(first), m.prim, first) for m in members])

    def frames(self):
        """(time code, float32 world points) per frame; skinning baked a chunk at a time."""
        import numpy as np
        from pxr import Gf, Usd, UsdSkel
        session = self.stage.GetSessionLayer()
        self.stage.SetEditTarget(session)
        for start in range(0, len(self.times), SKEL_CHUNK):
            chunk = self.times[start:start + SKEL_CHUNK]
            if self.roots:
                session.Clear()
                for root in self.roots:
                    if not UsdSkel.BakeSkinning(root, Gf.Interval(chunk[0], chunk[-1])):
                        raise DumpError(f"{self.name}: {root.GetPath()}: UsdSkel.BakeSkinning failed")
            for t in chunk:
                time = Usd.TimeCode(t)
                parts = []
                for m in self.members:
                    value = m.mesh.GetPointsAttr().Get(time)
                    if value is None or len(value) != m.vertex_count:
                        got = 0 if value is None else len(value)
                        raise DumpError(f"{self.name}: {m.path}: topology changes over time ({got} points at "
                                        f"time {t:g}, {m.vertex_count} at time {self.times[0]:g})")
                    parts.append(to_world(np.asarray(value, dtype="<f4"), m.prim, time))
                yield t, np.concatenate(parts)
        session.Clear()


def to_world(points, prim, time):
    """Points in the prim's space to world space at `time`, as float32 xyz rows."""
    import numpy as np
    from pxr import UsdGeom
    m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time), dtype=np.float64)
    return (np.asarray(points, dtype=np.float64).reshape(-1, 3) @ m[:3, :3] + m[3, :3]).astype("<f4")


def moved_by_transforms(prim):
    """", it moves by its transforms, as one rigid part" when the prim or a parent has
    time-varying transforms, else ""."""
    from pxr import UsdGeom
    while prim and prim.IsValid() and not prim.IsPseudoRoot():
        xformable = UsdGeom.Xformable(prim)
        if xformable and xformable.TransformMightBeTimeVarying():
            return "; it moves by its transforms, as one rigid part"
        prim = prim.GetParent()
    return ""


def shared_skeleton_notes(jobs):
    """One line per skeleton that skins several of the meshes: each mesh is segmented on its
    own, which is seldom what a rigger of that character wants."""
    by_skeleton = {}
    for job in jobs:
        if job.skin:
            skeleton = str(job.skin.skel_query.GetPrim().GetPath())
            by_skeleton.setdefault(skeleton, []).append(job.path)
    notes = []
    for skeleton, paths in by_skeleton.items():
        if len(paths) > 1:
            shown = ", ".join(paths[:3]) + (", ..." if len(paths) > 3 else "")
            notes.append(f"{len(paths)} meshes are skinned to {skeleton} ({shown}): each is segmented "
                         "on its own; to segment the character as one, use --together instead")
    return notes


def dump(args, out):
    from pxr import UsdGeom
    stage = open_stage(args.stage)
    root_was_dirty = stage.GetRootLayer().dirty
    frames = parse_frames(args.frames) if args.frames else None
    if args.together:
        members = animated_meshes(stage, args.stage, frames, bind_pose=False, world=True)
        job = TogetherJob(stage, args.stage, members, frames, args.bind_pose)
        if args.check_layer:
            check_layer(stage, members, args)
        # World space: the stage's own up axis.
        write_mesh(out, job, 0, 1, FLAG_TOGETHER | (FLAG_Z_UP if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
                                                    else 0))
        if stage.GetRootLayer().dirty and not root_was_dirty:
            raise DumpError(f"{args.stage}: internal error: the source layer was edited in memory")
        return
    if args.all_meshes:
        jobs, flags = animated_meshes(stage, args.stage, frames, args.bind_pose), FLAG_ALL_MESHES
    else:
        prim = find_mesh(stage, args.stage, args.prim)
        jobs, flags = [MeshJob(stage, args.stage, prim, frames, args.bind_pose)], 0
    if args.check_layer:
        check_layer(stage, jobs, args)
    for i, job in enumerate(jobs):
        write_mesh(out, job, i, len(jobs), flags | up_flag(stage, job))
    if stage.GetRootLayer().dirty and not root_was_dirty:
        raise DumpError(f"{args.stage}: internal error: the source layer was edited in memory")


def up_flag(stage, job):
    """The flag naming the mesh's own axis that points up in the stage (its points are in the
    mesh's space; Blender's "convert orientation" keeps them Z-up under a parent turned Y-up)."""
    from pxr import Gf, Usd, UsdGeom
    up = Gf.Vec3d(0, 0, 1) if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z else Gf.Vec3d(0, 1, 0)
    time = Usd.TimeCode(job.times[0]) if len(job.times) else Usd.TimeCode.Default()
    to_world = UsdGeom.Xformable(job.prim).ComputeLocalToWorldTransform(time)
    if abs(to_world.GetDeterminant()) < 1e-12:
        local = up
    else:
        local = to_world.GetInverse().TransformDir(up)
    axis = max(range(3), key=lambda i: abs(local[i]))
    return (FLAG_X_UP, 0, FLAG_Z_UP)[axis]


def check_layer(stage, jobs, args):
    """The checks usd_write_labels.py will make of the layer, done before the frames are read."""
    problem = layer_path_problem(args.check_layer) or source_layer_problem(stage, args.check_layer)
    for job in jobs:
        problem = problem or instance_problem(args.stage, job.prim)
        if args.subsets:
            problem = problem or subset_name_problem(job.prim, args.family)
    if problem:
        raise DumpError(problem)


def main():
    parser = argparse.ArgumentParser(prog="usd_dump.py", description=__doc__.split("\n")[0])
    parser.add_argument("stage", help="USD stage (usda, usdc, usdz)")
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--prim", help="path of the Mesh prim, e.g. /World/Char/Body")
    which.add_argument("--all-meshes", action="store_true", help="every Mesh with animated points")
    which.add_argument("--together", action="store_true",
                       help="every Mesh that moves, as one record in world space (one character)")
    which.add_argument("--list", action="store_true",
                       help="print the path of every Mesh with animated points, one per line, and stop")
    parser.add_argument("--frames", help="only time codes START-END (inclusive)")
    parser.add_argument("--no-bind-pose", dest="bind_pose", action="store_false",
                        help="leave out a skinned mesh's bind pose (rigidseg then takes the first frame as the rest pose)")
    parser.add_argument("-o", "--output", default="-", help="output file, or - for stdout (default)")
    parser.add_argument("--check-layer", metavar="LAYER", help="first check that a labels layer can be written at LAYER")
    parser.add_argument("--subsets", action="store_true", help="with --check-layer: the layer will hold GeomSubsets")
    parser.add_argument("--family", default="rigidSegment", help="with --check-layer --subsets: their family name")
    args = parser.parse_args()
    import_usd()

    if args.list:
        try:
            stage = open_stage(args.stage)
            frames = parse_frames(args.frames) if args.frames else None
            for job in animated_meshes(stage, args.stage, frames, bind_pose=False, check_points=False,
                                       report=False):
                print(job.path)
        except DumpError as e:
            fail(e)
        return
    if args.output == "-":
        try:
            dump(args, sys.stdout.buffer)
            sys.stdout.buffer.flush()
        except BrokenPipeError:
            # The reader went away (it reports why); do not add a traceback.
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(1)
        except DumpError as e:
            fail(e)
        return
    if os.path.exists(args.output) and not os.path.isfile(args.output):
        # A device or pipe (-o /dev/null, a fifo): write straight in; never rename over it.
        try:
            with open(args.output, "wb") as out:
                dump(args, out)
        except DumpError as e:
            fail(e)
        except OSError as e:
            fail(f"{e.filename or args.output}: {e.strerror}")
        return
    temp = os.path.join(os.path.dirname(os.path.abspath(args.output)),
                        f".{os.path.basename(args.output)}.tmp-{os.getpid()}")
    try:
        with open(temp, "wb") as out:
            dump(args, out)
        os.replace(temp, args.output)
    except DumpError as e:
        fail(e)
    except OSError as e:
        fail(f"{e.filename or args.output}: {e.strerror}")
    finally:
        if os.path.exists(temp):
            os.remove(temp)


if __name__ == "__main__":
    main()
