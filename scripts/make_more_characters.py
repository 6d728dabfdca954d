#!/usr/bin/env python3
"""Held-out skinned characters, made after the default method's rules were fixed and used only
to check them: a bird (wings of three links, two neck links), a low-poly octopus (six arms of
four links, no mirror), a film-resolution hand (four fingers and a thumb of three links) and a
snake (a head and nine body links), and the biped as a game character (no finger bones,
about 2,000 triangles). Same build, weights and poses as
make_skinned_characters.py, whose bone table format they use.

    PY=python-with-bpy   # pip install bpy==4.5.4 (Python 3.11); not used by CI
    $PY scripts/make_more_characters.py SEED OUTDIR [bird-mid] [octopus-lowpoly] [hand-film]
        [snake-mid] [biped-lowpoly]
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_skinned_characters as m  # noqa: E402 (sets up bpy)


def bird():
    # facing -Y, Z up; wings spread along x (three links), legs of three links, a tail
    B = [
        ("pelvis", (0, 0.15, 0.50), (0, -0.05, 0.55), None, 0.11, 0.12, 1, "spine"),
        ("chest", (0, -0.05, 0.55), (0, -0.22, 0.62), "pelvis", 0.12, 0.10, 1, "spine"),
        ("neck1", (0, -0.22, 0.62), (0, -0.28, 0.76), "chest", 0.06, 0.05, 1, "neck"),
        ("neck2", (0, -0.28, 0.76), (0, -0.30, 0.90), "neck1", 0.05, 0.045, 1, "neck"),
        ("head", (0, -0.30, 0.90), (0, -0.44, 0.93), "neck2", 0.06, 0.015, 2, "head"),
        ("tail", (0, 0.15, 0.50), (0, 0.42, 0.52), "pelvis", 0.07, 0.02, 2, "tail"),
        ("humerus.L", (0.08, -0.15, 0.64), (0.28, -0.12, 0.66), "chest", 0.04, 0.03, 1, "upper"),
        ("ulna.L", (0.28, -0.12, 0.66), (0.50, -0.08, 0.66), "humerus.L", 0.03, 0.025, 1, "lower"),
        ("wingtip.L", (0.50, -0.08, 0.66), (0.72, -0.02, 0.65), "ulna.L", 0.025, 0.008, 2, "hand"),
        ("thigh.L", (0.07, 0.05, 0.45), (0.09, -0.02, 0.28), "pelvis", 0.05, 0.03, 1, "upper"),
        ("shin.L", (0.09, -0.02, 0.28), (0.09, 0.04, 0.08), "thigh.L", 0.022, 0.018, 1, "lower"),
        ("foot.L", (0.09, 0.04, 0.08), (0.09, -0.08, 0.02), "shin.L", 0.02, 0.012, 1, "foot"),
    ]
    return dict(name="bird-mid", bones=m.mirror(B), subsurf=2, hinge_sign={"shin": -1, "ulna": 1})


def octopus():
    # a mantle and six arms of four links spread radially, curling down to the ground
    B = [("mantle", (0, 0, 0.35), (0, 0, 0.65), None, 0.16, 0.10, 2, "spine")]
    for i in range(6):
        a = 2 * math.pi * i / 6
        c, s = math.cos(a), math.sin(a)
        p = (0.12 * c, 0.12 * s, 0.30)
        prev = "mantle"
        for k in range(4):
            r0 = 0.14 + 0.13 * k
            q = ((r0 + 0.13) * c, (r0 + 0.13) * s, max(0.30 - 0.07 * (k + 1), 0.04))
            name = f"arm{i}_{k}"
            B.append((name, p, q, prev, 0.045 - 0.009 * k, 0.036 - 0.008 * k, 1, "tail"))
            prev, p = name, q
    return dict(name="octopus-lowpoly", bones=B, subsurf=1, decimate=0.6)


def hand():
    # a right hand lying flat, fingers along -Y: four fingers and a thumb of three links
    B = [("palm", (0, 0.0, 0.0), (0, -0.09, 0.0), None, 0.035, 0.04, 3, "hand")]
    for i, x in enumerate([-0.03, -0.01, 0.01, 0.03]):
        p = (x, -0.095, 0.0)
        prev = "palm"
        for k, ln in enumerate([0.045, 0.028, 0.022]):
            q = (x * (1 + 0.1 * (k + 1)), p[1] - ln, 0.0)
            name = f"f{i}_{k}"
            B.append((name, p, q, prev, 0.009 - 0.001 * k, 0.008 - 0.001 * k, 2, "finger"))
            prev, p = name, q
    p = (-0.035, -0.03, 0.0)
    prev = "palm"
    for k, ln in enumerate([0.035, 0.03, 0.025]):
        q = (p[0] - ln * 0.8, p[1] - ln * 0.6, 0.0)
        name = f"thumb{k}"
        B.append((name, p, q, prev, 0.012 - 0.001 * k, 0.010 - 0.001 * k, 2, "finger"))
        prev, p = name, q
    return dict(name="hand-film", bones=B, subsurf=3)


def snake():
    # a head and nine body links along +Y
    B = [("head", (0, -0.1, 0.05), (0, -0.25, 0.05), None, 0.045, 0.02, 2, "head")]
    prev, y = "head", -0.1
    for k in range(9):
        name = f"body{k}"
        B.append((name, (0, y, 0.05), (0, y + 0.15, 0.05), prev, 0.05 - 0.002 * k, 0.05 - 0.002 * (k + 1), 2, "spine"))
        prev, y = name, y + 0.15
    return dict(name="snake-mid", bones=B, subsurf=2)


def game_biped():
    # the biped of make_skinned_characters.py as a game character: no finger bones (the hand is
    # one bone), one subdivision, decimated to about 2,000 triangles
    bones = [b for b in m.biped()["bones"] if not b[0].startswith(("finger", "thumb"))]
    return dict(name="biped-lowpoly", bones=bones, subsurf=1, decimate=0.5,
                hinge_sign={"shin": -1, "forearm": 1})


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit("usage: make_more_characters.py SEED OUTDIR [bird-mid] [octopus-lowpoly] "
                 "[hand-film] [snake-mid] [biped-lowpoly]")
    seed, m.OUT = int(sys.argv[1]), sys.argv[2]
    which = sys.argv[3:] or ["bird-mid", "octopus-lowpoly", "hand-film", "snake-mid",
                             "biped-lowpoly"]
    for ch in (bird(), octopus(), hand(), snake(), game_biped()):
        if ch["name"] in which:
            m.make(ch, seed=seed)
