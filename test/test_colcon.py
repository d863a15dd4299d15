"""`colcon build` of the package, and its executables found the way `ros2 run` finds them:
the ament index marker under a prefix of AMENT_PREFIX_PATH, then <prefix>/lib/flycast_ros/."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
EXECUTABLES = ("flycast_node", "flycast_sim", "flycast_play", "flycast_bag")


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    base = tmp_path_factory.mktemp("colcon")
    colcon = VENV_BIN / "colcon"
    if not colcon.exists():
        pytest.skip("colcon is not installed in this environment (requirements.txt pins it)")
    subprocess.run(
        [str(colcon), "build", "--base-paths", str(ROOT), "--build-base", str(base / "build"),
         "--install-base", str(base / "install")],
        cwd=base, check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    return base / "install" / "flycast_ros"


def _ros2_run_path(prefix: Path, executable: str) -> Path:
    """What `ros2 run flycast_ros EXE` executes, via the ament index (ament_index_python)."""
    from ament_index_python.packages import get_package_prefix

    env_before = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = str(prefix)
    try:
        found = Path(get_package_prefix("flycast_ros"))
    finally:
        if env_before is None:
            del os.environ["AMENT_PREFIX_PATH"]
        else:
            os.environ["AMENT_PREFIX_PATH"] = env_before
    return found / "lib" / "flycast_ros" / executable


def test_colcon_installs_the_package_for_ros2_run(install):
    assert (install / "share/ament_index/resource_index/packages/flycast_ros").exists()
    assert (install / "share/flycast_ros/package.xml").exists()
    assert (install / "share/flycast_ros/msg_configs/benchmark.yaml").exists()
    for exe in EXECUTABLES:
        path = _ros2_run_path(install, exe)
        assert path.is_file() and os.access(path, os.X_OK), path


def _env(install: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "_ROS_WHEELS_BOOTSTRAP_COMPLETE"}
    env["AMENT_PREFIX_PATH"] = str(install)
    return env


def test_installed_executables_start(install, tmp_path):
    sim = _ros2_run_path(install, "flycast_sim")
    scenario = install / "share/flycast_ros/msg_configs/benchmark.yaml"
    out = subprocess.run(
        [str(sim), str(scenario), "--out", str(tmp_path / "r.npz"), "--quiet",
         "--set", "duration=0.05", "--set", "solver.ds=0.1"],
        env=_env(install), capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "r.npz").exists()
    node = _ros2_run_path(install, "flycast_node")
    bad = subprocess.run(
        [str(node), "--ros-args", "-p", "publish_rate:=-5.0"],
        env={**_env(install), "ROS_LOG_DIR": str(tmp_path)},
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert bad.returncode == 2
    assert "publish_rate" in bad.stderr + bad.stdout
