"""Physics and numerics of the fly line (Gatti-Bono & Perkins 2002); numpy/scipy only, no ROS.

The compiled kernels are cached on disk by numba, which keys each function's cache on its
own source file alone: a kernel that calls one from another file (the block solver's Newton
loop calls the model's equations and the shared stopping rule) would go on running the old
callee after an edit of that file. Unless a cache folder was chosen (``NUMBA_CACHE_DIR`` or
numba's config), the cache therefore lives in a folder named by a hash of all the core's
sources (:func:`source_keyed_cache_dir`), so any edit of the core compiles afresh (some
20-40 s, once). Where the package's folder is not writable, the folder goes under the
user's cache (``$XDG_CACHE_HOME`` or ``~/.cache``, ``flycast_ros/``). numba's setting is
process-wide: other packages' cached kernels then share the folder.

LLVM's loop vectoriser is turned off, process-wide too, unless ``NUMBA_LOOP_VECTORIZE`` is
set (:func:`_turn_off_loop_vectoriser`). A kernel's cached object holds its own copy of
every kernel it calls, optimised a second time with it, and a process that loads the caller
before the callee runs that copy. Vectorised on that second pass, the copy of the block
solver's factorisation ran at half the original's speed (about 250 against 120 us on 251
nodes, by hand), and the benchmark cast from the cache about 10 % slower than freshly
compiled; without the vectoriser the copies run as fast as the originals (the original
factorisation's machine code has no packed arithmetic either) and the cast from the cache
6 % faster than with it (benchmarks/results/loop_vectorizer.md).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba


def source_keyed_cache_dir(root: Path, base: Path | None = None) -> Path:
    """The numba cache folder for the sources under ``root``: ``base/numba-<hash>`` (``base``
    defaults to ``root/__pycache__``), the hash over every regular ``*.py`` file's relative
    path and contents (editor lock files and other dot-files left out) and over the setting
    of LLVM's loop vectoriser, which changes the compiled code."""
    digest = hashlib.sha256(f"LOOP_VECTORIZE={numba.config.LOOP_VECTORIZE}".encode())
    for path in sorted(root.rglob("*.py")):
        if path.name.startswith(".") or not path.is_file():
            continue
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    base = root / "__pycache__" if base is None else base
    return base / f"numba-{digest.hexdigest()[:16]}"


def _choose_cache_dir() -> None:
    """Set numba's cache folder to the source-keyed one, unless one was chosen."""
    if os.environ.get("NUMBA_CACHE_DIR") or numba.config.CACHE_DIR:
        return
    root = Path(__file__).resolve().parent
    try:
        if os.access(root, os.W_OK):
            folder = source_keyed_cache_dir(root)
        else:
            user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
            folder = source_keyed_cache_dir(root, user / "flycast_ros")
    except OSError:  # a source vanished mid-walk (a checkout): numba's own locations
        return
    numba.config.CACHE_DIR = str(folder)


def _turn_off_loop_vectoriser() -> None:
    """Compile without LLVM's loop vectoriser (see the module's docstring), unless
    ``NUMBA_LOOP_VECTORIZE`` says otherwise; numba reads the setting at every compilation."""
    if "NUMBA_LOOP_VECTORIZE" not in os.environ:
        numba.config.LOOP_VECTORIZE = 0


_turn_off_loop_vectoriser()
_choose_cache_dir()
