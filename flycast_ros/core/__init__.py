"""Physics and numerics of the fly line (Gatti-Bono & Perkins 2002); numpy/scipy only, no ROS.

The compiled kernels are cached on disk by numba, which keys each function's cache on its
own source file alone: a kernel that calls one from another file (the block solver's Newton
loop calls the model's equations and the shared stopping rule) would go on running the old
callee after an edit of that file. Unless ``NUMBA_CACHE_DIR`` is set, the cache therefore
lives in a folder named by a hash of all the core's sources (:func:`source_keyed_cache_dir`),
so any edit of the core compiles afresh (some 20-35 s, once).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba


def source_keyed_cache_dir(root: Path) -> Path:
    """The numba cache folder for the sources under ``root``: ``root/__pycache__/numba-<hash>``,
    the hash over every ``*.py`` file's relative path and contents."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return root / "__pycache__" / f"numba-{digest.hexdigest()[:16]}"


if not os.environ.get("NUMBA_CACHE_DIR"):
    numba.config.CACHE_DIR = str(source_keyed_cache_dir(Path(__file__).resolve().parent))
