"""numba's on-disk cache is keyed by the core's sources, so an edit of a callee's file is
never run from a stale cache of its caller (numba itself keys a function on its own file)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba

import flycast_ros.core
from flycast_ros.core import source_keyed_cache_dir

CORE = Path(flycast_ros.core.__file__).resolve().parent


def test_any_edit_of_a_core_source_moves_the_cache(tmp_path):
    root = tmp_path / "core"
    shutil.copytree(CORE, root, ignore=shutil.ignore_patterns("__pycache__"))
    first = source_keyed_cache_dir(root)
    assert first.parent == root / "__pycache__" and first == source_keyed_cache_dir(root)
    callee = root / "solvers" / "common.py"
    callee.write_text(callee.read_text().replace("CHORD_RATE = 0.5", "CHORD_RATE = 0.6"))
    edited = source_keyed_cache_dir(root)
    assert edited != first
    (root / "solvers" / "renamed.py").write_text("")  # a new file counts too
    assert source_keyed_cache_dir(root) not in (first, edited)


def _cache_dir_in_a_fresh_interpreter(env: dict) -> str:
    code = "import flycast_ros.core, numba; print(numba.config.CACHE_DIR)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=60, check=True)  # fmt: skip
    return out.stdout.strip()


def test_dot_files_and_dangling_links_are_left_out(tmp_path):
    """An editor's lock file (a dangling symlink named .#model.py) neither breaks the import
    nor moves the cache."""
    root = tmp_path / "core"
    shutil.copytree(CORE, root, ignore=shutil.ignore_patterns("__pycache__"))
    before = source_keyed_cache_dir(root)
    (root / ".#model.py").symlink_to(root / "no-such-file")
    assert source_keyed_cache_dir(root) == before


def test_the_core_sets_the_keyed_cache_unless_the_user_chose_one(tmp_path):
    """The kernels themselves cache there: the folder is set before any of them is made."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    assert _cache_dir_in_a_fresh_interpreter(env) == str(source_keyed_cache_dir(CORE))
    from flycast_ros.core.solvers import block

    if not os.environ.get("NUMBA_CACHE_DIR"):
        keyed = source_keyed_cache_dir(CORE)
        assert Path(block._newton_solve._cache._cache_path).is_relative_to(keyed)
    chosen = str(tmp_path / "mine")
    assert _cache_dir_in_a_fresh_interpreter(env | {"NUMBA_CACHE_DIR": chosen}) == chosen


def _vectoriser_in_a_fresh_interpreter(env: dict) -> int:
    code = "import flycast_ros.core, numba; print(numba.config.LOOP_VECTORIZE)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=60, check=True)  # fmt: skip
    return int(out.stdout.strip())


def test_the_core_turns_the_loop_vectoriser_off_unless_the_user_set_it():
    """The kernels compile without LLVM's loop vectoriser (a cached caller's vectorised copies
    of its callees ran slower: benchmarks/results/loop_vectorizer.md); a setting in the
    environment wins."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_LOOP_VECTORIZE"}
    assert _vectoriser_in_a_fresh_interpreter(env) == 0
    assert _vectoriser_in_a_fresh_interpreter(env | {"NUMBA_LOOP_VECTORIZE": "1"}) == 1


def test_the_vectoriser_setting_moves_the_cache(tmp_path, monkeypatch):
    """Code compiled with the vectoriser is not loaded without it, nor the other way round."""
    root = tmp_path / "core"
    shutil.copytree(CORE, root, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(numba.config, "LOOP_VECTORIZE", 0)
    off = source_keyed_cache_dir(root)
    monkeypatch.setattr(numba.config, "LOOP_VECTORIZE", 1)
    assert source_keyed_cache_dir(root) != off
