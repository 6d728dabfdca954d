#!/usr/bin/env python3
"""Score the joint tree `rigidseg motion` wrote against a rig's own bone hierarchy.

    python3 scripts/joint_tree_quality.py OUTDIR SET [--json]

OUTDIR is what `rigidseg segment` then `rigidseg motion` wrote (vertex_labels.npy, report.json's
"motion"); SET holds gt_vertex_labels.txt (a bone per vertex) and bone_parents.txt ("BONE PARENT"
per line, -1 for a root), as scripts/asset_to_set.py writes them. Each segment stands for the bone
most of its vertices follow; a link (segment → parent) is right when the parent stands for the
segment's bone itself (a bone split in two) or for the nearest bone up the hierarchy that some
segment stands for (bones merged away are skipped), or the other way round (the tree's root, the
largest segment, need not be the rig's). Prints "R of N links join bones the rig joins (D in
the rig's direction)" and the wrong ones.
"""
import argparse
import json
import os
import sys

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("outdir")
    ap.add_argument("set")
    ap.add_argument("--json", action="store_true", help="print the counts as JSON")
    args = ap.parse_args()
    try:
        report = json.load(open(os.path.join(args.outdir, "report.json")))
        segments = report["motion"]["segments"]
        labels = np.load(os.path.join(args.outdir, "vertex_labels.npy"))
        truth = np.loadtxt(os.path.join(args.set, "gt_vertex_labels.txt"), dtype=int, ndmin=1)
        parent_of = {}
        for line in open(os.path.join(args.set, "bone_parents.txt")):
            bone, parent = (int(x) for x in line.split())
            parent_of[bone] = parent
    except (OSError, KeyError, ValueError) as e:
        sys.exit(f"joint_tree_quality.py: error: {e} (OUTDIR needs `rigidseg motion`; SET a bone_parents.txt)")
    if len(labels) != len(truth):
        sys.exit(f"joint_tree_quality.py: error: {len(labels)} vertex labels against {len(truth)} truth labels")
    bone_of = {}
    for s in np.unique(labels[labels >= 0]):
        bones, counts = np.unique(truth[labels == s], return_counts=True)
        bone_of[int(s)] = int(bones[np.argmax(counts)])
    present = set(bone_of.values())

    def up(bone):
        """The nearest bone up the hierarchy that some segment stands for (-1: none)."""
        want, seen = parent_of.get(bone, -1), set()
        while want >= 0 and want not in present and want not in seen:
            seen.add(want)
            want = parent_of.get(want, -1)
        return want

    right, directed, wrong = 0, 0, []
    for seg in segments:
        if seg["parent"] < 0 or seg["label"] not in bone_of or seg["parent"] not in bone_of:
            continue
        me, got = bone_of[seg["label"]], bone_of[seg["parent"]]
        if got in (me, up(me)):
            right, directed = right + 1, directed + 1
        elif up(got) == me:
            right += 1  # the rig's joint, turned round (the tree's root is another bone)
        else:
            wrong.append({"segment": seg["label"], "bone": me, "parent_bone": got, "expected": up(me)})
    links = right + len(wrong)
    if args.json:
        print(json.dumps({"right": right, "directed": directed, "links": links, "wrong": wrong}))
    else:
        print(f"{right} of {links} links join bones the rig joins ({directed} in the rig's direction)")
        for w in wrong:
            print(f"  segment {w['segment']} (bone {w['bone']}) hangs off bone {w['parent_bone']}, "
                  f"expected {w['expected']}")


if __name__ == "__main__":
    main()
