"""What usd_dump.py and usd_write_labels.py share: one-line errors and the usd-core check."""
import os
import sys

PIP_HINT = "pip install usd-core numpy"


def fail(message):
    """Print `TOOL: error: MESSAGE` (one line) and exit 2."""
    tool = os.path.basename(sys.argv[0]) or "rigidseg"
    sys.stderr.write(f"{tool}: error: {message}\n")
    sys.exit(2)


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
