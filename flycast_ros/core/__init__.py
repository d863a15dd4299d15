"""Physics and numerics of the fly line (Gatti-Bono & Perkins 2002); numpy/scipy/numba, no ROS.

Compiled kernels: settings and cache
------------------------------------
Importing the core changes no process-wide setting. The programs that run it (flycast_sim,
flycast_node, the test suite, the benchmarks) call :func:`configure_numba` first, which sets
two numba settings for their process, as environment variables (so that numba's own
re-reading of its configuration, and child processes, keep them):

* **The cache folder**: a folder of the user's cache (``$XDG_CACHE_HOME`` or
  ``~/.cache``, then ``flycast_ros/``; :func:`user_cache_dir`), never the package's folders
  or an install tree, named by a hash of all the core's sources
  (:func:`source_keyed_cache_dir`). numba keys each function's cache on its own source file
  alone: a kernel that calls one from another file (the block solver's Newton loop calls the
  model's equations and the shared stopping rule) would go on running the old callee after
  an edit of that file. Keyed on every source, any edit of the core compiles afresh (tens of
  seconds, once); an installed copy of the same sources shares the folder (numba keeps one
  sub-folder per source location). ``NUMBA_CACHE_DIR`` set by the user wins (then clear it
  after editing the core).
* **LLVM's loop vectoriser is off**, unless ``NUMBA_LOOP_VECTORIZE`` is set. A kernel's
  cached object holds its own copy of every kernel it calls, optimised a second time with
  it, and a process that loads the caller before the callee runs that copy. Vectorised on
  that second pass, the copy of the block solver's factorisation ran markedly slower than
  the original, whose machine code has no packed arithmetic either; without the vectoriser
  the copies run as fast as the originals (docs/performance.md). The setting changes the
  compiled code, so it is part of the cache folder's key.

Kernels made before the call (the core imported first) are pointed at the folder too.
:func:`compile_kernels` runs a warm-up (steps that call the kernels) and says whether numba
compiled anything, and how long it took, so that a cold start can say so in its log.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

CORE = Path(__file__).resolve().parent
"""The core's source folder (the sources the cache folder is keyed on)."""

CACHE_APP = "flycast_ros"
"""The application's folder in the user's cache."""


def user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/flycast_ros``, or ``~/.cache/flycast_ros`` when XDG_CACHE_HOME is
    unset or not absolute (the XDG base directory specification)."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"
    return base / CACHE_APP


def source_keyed_cache_dir(root: Path, base: Path, loop_vectorize: int) -> Path:
    """The numba cache folder for the sources under ``root``: ``base/numba-<hash>``, the hash
    over every regular ``*.py`` file's relative path and contents (editor lock files and
    other dot-files left out) and over the setting of LLVM's loop vectoriser
    (``loop_vectorize``, 0 or 1), which changes the compiled code."""
    digest = hashlib.sha256(f"LOOP_VECTORIZE={int(loop_vectorize)}".encode())
    for path in sorted(root.rglob("*.py")):
        if path.name.startswith(".") or not path.is_file():
            continue
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return base / f"numba-{digest.hexdigest()[:16]}"


def _writable_base() -> Path:
    """:func:`user_cache_dir`, created if need be; a per-user folder of the temporary
    directory where it cannot be (no home, a read-only one): numba would otherwise fall back
    to the package's own ``__pycache__``."""
    base = user_cache_dir()
    try:
        base.mkdir(parents=True, exist_ok=True)
        if os.access(base, os.W_OK):
            return base
    except OSError:
        pass
    return Path(tempfile.gettempdir()) / f"{CACHE_APP}-{os.getuid()}"


def configure_numba() -> str:
    """Apply the core's numba settings to this process (see the module docstring) and return
    the cache folder. Call it before running any kernel; calling it again changes nothing."""
    import numba

    os.environ.setdefault("NUMBA_LOOP_VECTORIZE", "0")
    numba.config.reload_config()  # re-reads the NUMBA_* variables when one changed
    if not os.environ.get("NUMBA_CACHE_DIR"):
        folder = source_keyed_cache_dir(CORE, _writable_base(), numba.config.LOOP_VECTORIZE)
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
        numba.config.reload_config()
    _repoint_kernel_caches()
    return str(numba.config.CACHE_DIR)


def _core_kernels() -> list[Any]:
    """The cached numba dispatchers of the core's modules imported so far."""
    from numba.core.caching import FunctionCache
    from numba.core.dispatcher import Dispatcher

    kernels = []
    for name, module in list(sys.modules.items()):
        if module is None or not (name == __name__ or name.startswith(__name__ + ".")):
            continue
        for value in vars(module).values():
            if isinstance(value, Dispatcher) and isinstance(value._cache, FunctionCache):
                kernels.append(value)
    return kernels


def _repoint_kernel_caches() -> None:
    """Give every kernel made before the settings a cache in the configured folder (numba
    chooses a kernel's cache folder when the kernel is made, at import)."""
    for kernel in _core_kernels():
        if not kernel.overloads:  # not yet compiled nor loaded
            kernel.enable_caching()


@dataclass(frozen=True)
class KernelCompile:
    """What :func:`compile_kernels` found: ``compiled`` True when numba compiled a kernel (it
    was not in the cache), ``seconds`` the warm-up's wall time, ``cache_dir`` numba's cache
    folder."""

    compiled: bool
    seconds: float
    cache_dir: str


def compile_kernels(
    warm_up: Callable[[], object], log: Callable[[str], object] | None = None
) -> KernelCompile:
    """Run ``warm_up()`` (something that calls the kernels a program needs, e.g. a few steps
    of its simulator: :func:`steps_at_rest`), timed, and report whether numba compiled any
    kernel on the way. ``log`` hears, on a cold cache, that compiling starts (when the first
    compilation does) and, after the warm-up, how long it took."""
    import numba
    from numba.core import event

    cache_dir = str(numba.config.CACHE_DIR)
    started: list[float] = []

    class _FirstCompile(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            if not started:
                started.append(time.perf_counter())
                if log is not None:
                    log(
                        "compiling the line model's kernels (once after an install or an "
                        f"edit of the core) into {cache_dir or 'numba default cache'}"
                    )

        def on_end(self, ev: event.Event) -> None:
            pass

    t0 = time.perf_counter()
    with event.install_listener("numba:compile", _FirstCompile()):
        warm_up()
    seconds = time.perf_counter() - t0
    if started and log is not None:
        log(f"compiled the line model's kernels in {seconds:.1f} s")
    return KernelCompile(bool(started), seconds, cache_dir)


def steps_at_rest(*simulators: Any, steps: int = 2) -> None:
    """Take ``steps`` steps of each simulator with the rod tip held still, then a snapshot:
    they call the kernels of the simulator's solver, discretisation (its positions too) and
    time scheme (the first step from rest is backward Euler, the second the scheme's own).
    The simulators are spent: build fresh ones for work, or reset them. A step that fails is
    not an error here (it has called the kernels)."""
    from flycast_ros.core.rod_tip import HeldStill
    from flycast_ros.core.simulation import SolverFailure

    for sim in simulators:
        try:
            for _ in range(steps):
                sim.step(HeldStill(), None)
        except SolverFailure:
            pass
        sim.snapshot()
