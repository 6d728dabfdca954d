"""What usd_dump.py and usd_write_labels.py share: one-line errors and the usd-core check."""
import os
import sys

PIP_HINT = "pip install usd-core numpy"


def fail(message):
    """Print `TOOL: error: MESSAGE` (one line) and exit 2."""
    tool = os.path.basename(sys.argv[0]) or "rigidseg"
    sys.stderr.write(f"{tool}: error: {message}\n")
    sys.exit(2)


def one_line(text):
    """`text` (an exception, usually usd-core's) on one line. A damaged file's bytes can make
    usd-core's own message undecodable (str() raises UnicodeDecodeError): then say so instead of
    dying with a traceback."""
    try:
        text = str(text)
    except Exception:  # noqa: BLE001 - any failure to render the message
        text = "usd-core's message about it is not readable text (the file is damaged or is not USD)"
    return " ".join(text.split())


def require_usd():
    """Exit with the pip command that fixes it when usd-core or numpy is missing."""
    try:
        import pxr  # noqa: F401
    except ImportError:
        fail(f"{sys.executable}: cannot import pxr: usd-core is not installed for this Python; "
             f"fix with: {sys.executable} -m {PIP_HINT}")
    try:
        import numpy  # noqa: F401
    except ImportError:
        fail(f"{sys.executable}: cannot import numpy; fix with: {sys.executable} -m {PIP_HINT}")


LAYER_EXTENSIONS = (".usda", ".usdc", ".usd")


def topology_fingerprint(points, counts, indices):
    """`sha256:<hex>` of a mesh's stored connectivity, as rigidseg records it in report.json:
    point, face and index counts (u64 LE), then faceVertexCounts and faceVertexIndices (i32 LE)."""
    import hashlib
    import struct
    import numpy as np
    counts = np.asarray(counts, dtype="<i4")
    indices = np.asarray(indices, dtype="<i4")
    h = hashlib.sha256(struct.pack("<3Q", points, len(counts), len(indices)))
    h.update(counts.tobytes())
    h.update(indices.tobytes())
    return "sha256:" + h.hexdigest()


def layer_path_problem(path):
    """Why the labels layer cannot be written at `path` (None if it can): its ending, a folder
    in the way, or a folder that takes no new files. usd-core makes missing folders, so the
    nearest existing one is tried, with a file created and removed (the only sure test)."""
    if os.path.splitext(path)[1].lower() not in LAYER_EXTENSIONS:
        return f"{path}: the layer must end in .usda, .usdc or .usd"
    if os.path.isdir(path):
        return f"{path}: is a folder, not a layer file"
    folder = os.path.dirname(os.path.abspath(path))
    while not os.path.exists(folder):
        folder = os.path.dirname(folder)
    if not os.path.isdir(folder):
        return f"{path}: cannot write here: {folder} is a file, not a folder"
    probe = os.path.join(folder, f".rigidseg-probe-{os.getpid()}")
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        os.remove(probe)
    except OSError as e:
        return f"{path}: cannot write a layer in {folder}: {(e.strerror or str(e)).lower()}"
    return None


def source_layer_problem(stage, path):
    """None unless `path` is one of the layers `stage` is made of."""
    real = os.path.realpath(path)
    for layer in stage.GetUsedLayers():
        if layer.realPath and os.path.realpath(layer.realPath) == real:
            return f"{path}: is a layer of the source stage; refusing to overwrite it"
    return None


def subset_name_problem(prim, family):
    """None unless the prim already has children named like the subsets we would author."""
    prefix = family + "_"
    for child in prim.GetChildren():
        name = child.GetName()
        if name.startswith(prefix) and name[len(prefix):].isdigit():
            return (f"{child.GetPath()} already exists in the source (is a labels layer with subsets "
                    "already composed into it?); segment the stage without that layer, or write the "
                    "subsets under another family with scripts/usd_write_labels.py --family NAME")
    return None


def instance_problem(source, prim):
    """None unless `prim` lies inside an instanceable prim (an instance proxy): a layer cannot
    override anything there, so its primvars, subsets or skeleton binding would not compose."""
    if not prim.IsInstanceProxy():
        return None
    instance = prim.GetParent()
    while instance and not instance.IsInstance():
        instance = instance.GetParent()
    where = instance.GetPath() if instance else "an instanceable ancestor"
    return (f"{source}: {prim.GetPath()} is inside the instance {where} (instanceable = true), whose "
            f"meshes no layer can override; author instanceable = false on {where} (in the asset or a "
            "layer of your own), or leave out --usd-out (the labels stay in the output folder)")
