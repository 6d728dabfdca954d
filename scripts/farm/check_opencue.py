#!/usr/bin/env python3
"""Checks an OpenCue spec written by `rigidseg farm opencue` against OpenCue's own tools.

    check_opencue.py SPEC.xml SEGMENT_DIR

1. pyoutline (opencue-pyoutline) builds the same job — a Render layer `map` over the job's
   frames with its chunk size, a Util layer `reduce` depending layer-on-layer on it — and
   serialises it with its cue backend; the two specs must be the same XML (pyoutline's
   submitter-specific <email> and <uid> aside).
2. The layers' commands are run the way a dispatcher does: one map command per chunk with
   #FRAME_START#/#FRAME_END# substituted (the end not clipped to the range, which `--within`
   must handle), then the reduce command. The labels must equal SEGMENT_DIR's.
"""
import subprocess
import sys
import xml.etree.ElementTree as Et
from pathlib import Path

import outline
import outline.cuerun
import outline.depend
import outline.modules.shell
from outline.backend import cue


def canonical(element, drop=()):
    """(tag, attributes, text, children) with layout whitespace removed."""
    children = [canonical(c, drop) for c in element if c.tag not in drop]
    return element.tag, sorted(element.attrib.items()), (element.text or "").strip(), children


def main():
    spec_path, segment = Path(sys.argv[1]), Path(sys.argv[2])
    text = spec_path.read_text()
    doctype = '<!DOCTYPE spec PUBLIC "SPI Cue  Specification Language" "http://localhost:8080/spcue/dtd/cjsl-1.15.dtd">'
    assert doctype in text, "the spec names the cjsl 1.15 DTD as pyoutline does"
    ours = Et.fromstring(text)
    job = ours.find("job")
    layers = {layer.get("name"): layer for layer in job.find("layers")}
    assert list(layers) == ["map", "reduce"], list(layers)
    m, r = layers["map"], layers["reduce"]

    ol = outline.Outline(job.get("name"), frame_range=m.findtext("range"))
    map_layer = outline.modules.shell.Shell(
        "map", command=m.findtext("cmd"), range=m.findtext("range"), chunk=int(m.findtext("chunk")))
    reduce_layer = outline.modules.shell.Shell(
        "reduce", command=r.findtext("cmd"), range="1", chunk=1, type="Util")
    reduce_layer.depend_on(map_layer, outline.depend.DependType.LayerOnLayer)
    ol.add_layer(map_layer)
    ol.add_layer(reduce_layer)
    launcher = outline.cuerun.OutlineLauncher(
        ol, user=ours.findtext("user"), show=ours.findtext("show"), shot=ours.findtext("shot"))
    theirs = Et.fromstring(cue.serialize_simple(launcher).split("?>", 1)[1].split(">", 1)[1])
    a, b = canonical(ours), canonical(theirs, drop=("email", "uid"))
    if a != b:
        sys.exit(f"opencue: the spec differs from pyoutline's:\n  ours:      {a}\n  pyoutline: {b}")

    first, last = (int(x) for x in m.findtext("range").split("-"))
    chunk = int(m.findtext("chunk"))
    for start in range(first, last + 1, chunk):
        cmd = m.findtext("cmd").replace("#FRAME_START#", str(start)).replace("#FRAME_END#", str(start + chunk - 1))
        subprocess.run(["sh", "-c", cmd], check=True)
    subprocess.run(["sh", "-c", r.findtext("cmd") + " -q"], check=True)
    result = Path(r.findtext("cmd").split(" -o ")[1].split()[0].strip("'"))
    for f in ("face_labels.npy", "vertex_labels.npy"):
        if (result / f).read_bytes() != (segment / f).read_bytes():
            sys.exit(f"opencue: {result / f} differs from {segment / f}")
    print(f"opencue: spec equals pyoutline's; {len(range(first, last + 1, chunk))} map chunks and the reduce "
          "give the labels of one segment run")


if __name__ == "__main__":
    main()
