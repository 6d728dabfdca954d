#!/usr/bin/env python3
"""Held-out skinned characters on the bone layouts of Blender's bundled Rigify metarigs (the
Rigify add-on, GPL-2.0-or-later, in bpy's scripts/addons_core/rigify): a human as a game
character (no fingers, ~1.5k triangles) and at film resolution (five three-link fingers per
hand, palm bones dropped), a horse at both resolutions (legs of five links down to the hoof, a
four-link neck, a five-link tail, two-link ears; scapulae dropped), a wolf (hips, four back
links, two neck links, head and a four-link tail; scapulae, four-link legs), a bird (three-link
wings, three tail links) and a shark (a nine-link body, two-link pectoral fins, a forked tail
fin).

    PY=python-with-bpy   # pip install bpy==4.5.4 (Python 3.11); not used by CI
    $PY scripts/make_rigify_characters.py SEED OUTDIR [human-lowpoly] [human-film]
        [horse-lowpoly] [horse-film] [wolf-mid] [bird-mid] [shark-mid]

Each metarig is built by Rigify's own `create()` (the add-on is enabled in bpy), then reduced to
a body skeleton: the face rigs (lips, lids, brows, jaw, tongue, eyes), feathers, manes, paw
digits, breasts, pelvis and heel helpers and Rigify's other soft-tissue helper bones are dropped
(children of a dropped bone go to its parent), and bones shorter than a minimum length are
dropped too. What is left becomes a bone table in make_skinned_characters.py's format, with
radii per bone from the tables below; the body, automatic (heat) weights, seeded random poses and
the written set are that script's `make()` (Skin + Subdivision modifiers, nearest-bone fallback,
world-space poses). Writes OUTDIR/<name>/{rest.obj,poses/NNN.obj,gt_vertex_labels.txt,joints.txt,
weights_sparse.txt}. docs/quality.md ("Characters on Rigify's metarigs") has seeds 4242 and 5353
through scripts/quality.py.
"""
import importlib
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_skinned_characters as m  # noqa: E402 (sets up bpy)
import bpy  # noqa: E402

FACE = r"^(face|nose|lip|jaw|chin|cheek|brow|lid|forehead|temple|eye|teeth|tongue|skull|beak|mane)"


def metarig_bones(module):
    """(name, head, tail, parent) of every bone of a Rigify metarig, as its create() makes it."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.preferences.addon_enable(module="rigify")
    mod = importlib.import_module("rigify.metarigs." + module)
    arm = bpy.data.armatures.new("metarig")
    obj = bpy.data.objects.new("metarig", arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    mod.create(obj)
    bpy.ops.object.mode_set(mode="OBJECT")
    return [(b.name, tuple(b.head_local), tuple(b.tail_local), b.parent.name if b.parent else None)
            for b in arm.bones]


def reduce(bones, drop, min_len):
    """Drop bones matching `drop` or FACE (and whole subtrees under `face`) or shorter than min_len;
    their children go to the nearest kept ancestor. Returns kept bones, parents first."""
    parent = {n: p for n, _, _, p in bones}
    geo = {n: (h, t) for n, h, t, _ in bones}

    def under_face(n):
        while n:
            if n == "face":
                return True
            n = parent[n]
        return False

    def length(n):
        h, t = geo[n]
        return sum((a - b) ** 2 for a, b in zip(h, t)) ** 0.5

    kept = {n for n, *_ in bones
            if not re.search(drop, n) and not re.search(FACE, n) and not under_face(n) and length(n) >= min_len}
    out, done = [], set()

    def kept_parent(n):
        p = parent[n]
        while p and p not in kept:
            p = parent[p]
        return p

    def visit(n):
        if n in done:
            return
        p = kept_parent(n)
        if p:
            visit(p)
        done.add(n)
        out.append((n, geo[n][0], geo[n][1], p))

    for n, *_ in bones:
        if n in kept:
            visit(n)
    roots = [b for b in out if b[3] is None]
    assert len(roots) == 1, f"one root expected, got {[r[0] for r in roots]}"
    return out


def table(bones, radii, kinds, scale, seg_len, max_seg=5):
    """Bone table rows (name, head, tail, parent, r_head, r_tail, segments, kind); radii and
    kinds are (regex, value) lists, first match wins."""
    rows = []
    for n, h, t, p in bones:
        h = tuple(c * scale for c in h)
        t = tuple(c * scale for c in t)
        L = sum((a - b) ** 2 for a, b in zip(h, t)) ** 0.5
        rh, rt = next(v for pat, v in radii if re.search(pat, n))
        kind = next(v for pat, v in kinds if re.search(pat, n))
        segs = max(1, min(max_seg, round(L / seg_len)))
        rows.append((n, h, t, p, rh, rt, segs, kind))
    return rows


# ----------------------------------------------------------------------------------------------
# characters. All face -Y with Z up, as Rigify builds them.

HUMAN_RADII = [
    (r"^spine$", (0.15, 0.14)), (r"^spine\.001", (0.14, 0.13)), (r"^spine\.002", (0.13, 0.15)),
    (r"^spine\.003", (0.15, 0.11)), (r"^spine\.00[45]", (0.055, 0.05)),
    (r"^spine\.006", (0.09, 0.075)), (r"^shoulder", (0.06, 0.06)),
    (r"^upper_arm", (0.055, 0.042)), (r"^forearm", (0.04, 0.03)), (r"^hand", (0.03, 0.028)),
    (r"^thumb", (0.011, 0.008)), (r"^f_", (0.0095, 0.0075)),
    (r"^thigh", (0.09, 0.06)), (r"^shin", (0.055, 0.04)), (r"^foot", (0.045, 0.035)),
    (r"^toe", (0.035, 0.025)),
]
HUMAN_KINDS = [
    (r"^spine\.00[45]", "neck"), (r"^spine\.006", "head"), (r"^spine", "spine"),
    (r"^shoulder", "clav"), (r"^(upper_arm|thigh)", "upper"), (r"^(forearm|shin)", "lower"),
    (r"^hand", "hand"), (r"^(f_|thumb)", "finger"), (r"^(foot|toe)", "foot"),
]
HUMAN_DROP = r"^(breast|pelvis|heel|palm)|^ear"


def human(name, fingers, subsurf, decimate=None):
    drop = HUMAN_DROP + ("" if fingers else r"|^(f_|thumb)")
    bones = reduce(metarig_bones("human"), drop, 0.01)
    ch = dict(name=name, bones=table(bones, HUMAN_RADII, HUMAN_KINDS, 1.0, 0.05),
              subsurf=subsurf, hinge_sign={"shin": -1, "forearm": 1})
    if decimate:
        ch["decimate"] = decimate
    return ch


HORSE_RADII = [
    (r"^spine\.001", (0.26, 0.30)), (r"^spine\.00[2-5]", (0.31, 0.31)),
    (r"^spine\.006", (0.30, 0.20)), (r"^neck\.001", (0.18, 0.15)), (r"^neck\.002", (0.15, 0.12)),
    (r"^neck", (0.11, 0.10)), (r"^head", (0.10, 0.06)), (r"^ear", (0.03, 0.01)),
    (r"^tail\.00[12]", (0.07, 0.06)), (r"^tail", (0.055, 0.025)),
    (r"^upper_arm", (0.10, 0.07)), (r"^forearm", (0.065, 0.045)), (r"^thigh", (0.13, 0.08)),
    (r"^lower_leg", (0.07, 0.045)), (r"^(forefoot|hind_foot)", (0.04, 0.035)),
    (r"^(f_toe|r_toe)", (0.04, 0.045)), (r"hoof", (0.05, 0.05)),
]
HORSE_KINDS = [
    (r"^spine", "spine"), (r"^neck", "neck"), (r"^head", "head"), (r"^ear", "ear"),
    (r"^tail", "tail"), (r"^(upper_arm|thigh)", "upper"), (r"^(forearm|lower_leg)", "lower"),
    (r".", "foot"),
]
HORSE_DROP = r"^(breast|pelvis|hip$|chest$|abdomen$|shoulder|jaw|nose|eye|skull|mane)"


def horse(name, subsurf, decimate=None):
    bones = reduce(metarig_bones("Animals.horse"), HORSE_DROP, 0.05)
    ch = dict(name=name, bones=table(bones, HORSE_RADII, HORSE_KINDS, 1.0, 0.09),
              subsurf=subsurf, hinge_sign={"forearm": -1, "lower_leg": 1},
              ranges={"spine": ((6, 4, 6), 0), "foot": ((25, 5, 8), 0)})
    if decimate:
        ch["decimate"] = decimate
    return ch


WOLF_RADII = [  # the hips and tail (spine.004 back to spine) are in WOLF_TAIL
    (r"^spine\.00[5-7]", (0.13, 0.14)), (r"^spine\.008", (0.14, 0.09)),
    (r"^spine\.009", (0.075, 0.07)), (r"^spine\.010", (0.07, 0.075)),
    (r"^spine\.011", (0.08, 0.03)),
    (r"^shoulder", (0.07, 0.06)), (r"^front_thigh", (0.06, 0.04)), (r"^front_shin", (0.035, 0.028)),
    (r"^(front_foot|foot)", (0.026, 0.024)), (r"toe", (0.026, 0.022)),
    (r"^thigh", (0.08, 0.05)), (r"^shin", (0.045, 0.03)),
]
WOLF_TAIL = {"spine.004": (0.12, 0.12), "spine.003": (0.06, 0.055), "spine.002": (0.055, 0.045),
             "spine.001": (0.045, 0.03), "spine": (0.03, 0.01)}
WOLF_KINDS = [
    (r"^spine\.00[4-8]$", "spine"), (r"^spine\.(009|010)$", "neck"),
    (r"^spine\.011", "head"), (r"^spine", "tail"), (r"^shoulder", "clav"),
    (r"^(front_thigh|thigh)", "upper"), (r"^(front_shin|shin)", "lower"), (r".", "foot"),
]
WOLF_DROP = r"^(breast|pelvis|[fr]_(palm|pinky|ring|middle|index))"


def wolf(name="wolf-mid", subsurf=2, decimate=None):
    bones = reduce(metarig_bones("Animals.wolf"), WOLF_DROP, 0.03)
    radii = [(rf"^{re.escape(n)}$", r) for n, r in WOLF_TAIL.items()] + WOLF_RADII
    ch = dict(name=name, bones=table(bones, radii, WOLF_KINDS, 1.0, 0.06),
              subsurf=subsurf, hinge_sign={"shin": -1, "front_shin": 1})
    if decimate:
        ch["decimate"] = decimate
    return ch


BIRD_RADII = [  # after scaling by 5 (the metarig is 0.18 tall)
    (r"^spine\.003", (0.11, 0.12)), (r"^spine\.002", (0.11, 0.07)), (r"^spine\.001", (0.07, 0.05)),
    (r"^spine$", (0.05, 0.02)), (r"^spine\.004", (0.13, 0.12)), (r"^spine\.005", (0.12, 0.08)),
    (r"^spine\.006", (0.065, 0.055)), (r"^head", (0.065, 0.015)),
    (r"^shoulder", (0.05, 0.045)), (r"^Wing\.L|^Wing\.R", (0.04, 0.035)),
    (r"^Wing\.001", (0.035, 0.03)), (r"^Wing\.002", (0.03, 0.012)),
    (r"^thigh", (0.05, 0.035)), (r"^shin", (0.025, 0.02)), (r"^toe", (0.02, 0.012)),
]
BIRD_KINDS = [
    (r"^spine\.00[345]$", "spine"), (r"^spine(\.00[12])?$", "tail"), (r"^spine\.006", "neck"),
    (r"^head", "head"), (r"^shoulder", "clav"), (r"^(Wing\.[LR]|thigh)", "upper"),
    (r"^(Wing\.001|shin)", "lower"), (r".", "foot"),
]
BIRD_DROP = r"feather|^(pelvis|toes_parent|t_(ring|index|middle|thumb)|neck)"


def bird(name="bird-mid", subsurf=2):
    bones = reduce(metarig_bones("Animals.bird"), BIRD_DROP, 0.015)
    return dict(name=name, bones=table(bones, BIRD_RADII, BIRD_KINDS, 5.0, 0.06),
                subsurf=subsurf, hinge_sign={"shin": -1, "Wing": 1})


SHARK_RADII = [
    (r"^spine\.003", (0.22, 0.24)), (r"^spine\.002", (0.20, 0.13)), (r"^spine\.001", (0.13, 0.07)),
    (r"^spine$", (0.07, 0.05)), (r"^spine\.008", (0.24, 0.26)), (r"^spine\.004", (0.26, 0.26)),
    (r"^spine\.005", (0.26, 0.22)), (r"^spine\.006", (0.22, 0.15)), (r"^spine\.007", (0.15, 0.05)),
    (r"^back_fin\.T\.Bk", (0.06, 0.05)), (r"^back_fin\.T\.001", (0.05, 0.035)),
    (r"^back_fin\.T\.002", (0.035, 0.01)), (r"^back_fin\.B\.Bk", (0.05, 0.035)),
    (r"^back_fin\.B\.001", (0.035, 0.01)), (r"^mid_fin", (0.03, 0.01)),
    (r"^shoulder", (0.07, 0.06)), (r"^side_fin\.[LR]$", (0.06, 0.04)),
    (r"^side_fin\.[LR]\.001", (0.04, 0.01)), (r"^top_fin$", (0.07, 0.05)),
    (r"^top_fin\.001", (0.05, 0.01)), (r"^chest_fin", (0.035, 0.01)),
]
SHARK_KINDS = [(r"^spine", "spine"), (r"^side_fin\.[LR]\.001", "finger"), (r".", "ear")]
SHARK_DROP = r"^(eye|jaw)"


def shark(name="shark-mid", subsurf=2):
    bones = reduce(metarig_bones("Animals.shark"), SHARK_DROP, 0.05)
    return dict(name=name, bones=table(bones, SHARK_RADII, SHARK_KINDS, 1.0, 0.1),
                subsurf=subsurf,
                ranges={"spine": ((10, 8, 25), 0)})  # fins: the ear and finger ranges


CHARACTERS = {
    "human-lowpoly": lambda: human("human-lowpoly", False, 1, 0.5),
    "human-film": lambda: human("human-film", True, 3, 0.6),
    "horse-lowpoly": lambda: horse("horse-lowpoly", 1, 0.35),
    "horse-film": lambda: horse("horse-film", 3),
    "wolf-mid": lambda: wolf(),
    "bird-mid": lambda: bird(),
    "shark-mid": lambda: shark(),
}


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit("usage: make_rigify_characters.py SEED OUTDIR [" + "] [".join(CHARACTERS) + "]")
    seed = int(sys.argv[1])
    m.OUT = sys.argv[2]
    which = sys.argv[3:] or list(CHARACTERS)
    for name in which:
        ch = CHARACTERS[name]()  # the metarig is read before make() resets the scene
        m.make(ch, seed=seed)
