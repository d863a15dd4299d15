"""The offline command ``flycast_sim``."""

import re

import numpy as np
import pytest

from flycast_ros.cli.sim import main
from flycast_ros.config.diagnosis import UNRESOLVED_BENDING, diagnose
from flycast_ros.config.scenario import SCENARIO_KEYS, build_simulator, load_scenario_dict
from flycast_ros.core.model import F1
from flycast_ros.core.simulation import SolverFailure

KEYS_NT = ("dt", "iterations")
KEYS_NT_NN = ("x", "z", "tension", "shear", "curvature")
KEYS_NT_2 = ("tip_velocity", "fly_velocity")


def test_flycast_sim_writes_the_documented_arrays(tmp_path, capsys):
    scenario = tmp_path / "short.yaml"
    scenario.write_text("duration: 0.1\nsolver: {ds: 0.1}\noutput: {interval: 0.02}\n")
    out = tmp_path / "r.npz"
    assert main([str(scenario), "--out", str(out), "--set", "line.length=2.0", "--quiet"]) == 0
    data = np.load(out)
    nt, nn = data["t"].size, data["s"].size
    np.testing.assert_allclose(data["t"], [0, 0.02, 0.04, 0.06, 0.08, 0.1], atol=1e-12)
    assert nn == 41 and data["s"][-1] == 2.0  # 20 intervals and their midpoints (the default)
    for key in KEYS_NT:
        assert data[key].shape == (nt,)
    for key in KEYS_NT_NN:
        assert data[key].shape == (nt, nn)
        assert np.all(np.isfinite(data[key]))
    for key in KEYS_NT_2:
        assert data[key].shape == (nt, 2)
    assert data["wall_time"] > 0
    assert abs(data["x"][0, -1] + 2.0) < 1e-12  # laid out behind the rod tip
    assert "simulated" in capsys.readouterr().out


def test_flycast_sim_help_lists_every_scenario_key(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    for key in SCENARIO_KEYS:  # a paragraph each: name (type; ...), the description under it
        assert re.search(rf"^{re.escape(key.name)}  \({re.escape(key.type_name)}[;)]", text,
                         re.M), key.name  # fmt: skip
    assert re.search(r"^solver\.ds  \(float or null; default null; unit m; range > 0\)\n"
                     r"    between nodes", text, re.M)  # fmt: skip
    assert max(len(line) for line in text.splitlines()) <= 100


def test_flycast_sim_names_the_bad_key(tmp_path, capsys):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text("fly: {mass: -1}\n")
    assert main([str(scenario), "--out", str(tmp_path / "r.npz")]) == 2
    assert "fly.mass" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("setting", "status", "named"),
    [
        ("line.youngs_modulus=1", 2, "flycast_sim: line.youngs_modulus:"),  # rejected up front
        ("solver.tolerance=1e-13", 1, "likely cause: solver.tolerance:"),  # fails the first step
        ("solver.max_iterations=1", 1, "likely cause: solver.max_iterations:"),
    ],
)
def test_a_failing_setting_is_named_with_what_to_change(tmp_path, capsys, setting, status, named):
    scenario = tmp_path / "short.yaml"
    scenario.write_text("duration: 0.05\nsolver: {ds: 0.1}\n")
    assert main([str(scenario), "--out", str(tmp_path / "r.npz"), "--set", setting,
                 "--quiet"]) == status  # fmt: skip
    err = capsys.readouterr().err
    assert named in err and ("raise" in err.lower() or "lower" in err)


def test_a_failure_where_the_bending_is_not_resolved_names_the_line_stiffness():
    """diagnose() from the state: with tension enough to shrink the bending length far below
    the grid (a layer spread over more than UNRESOLVED_BENDING intervals) it names
    line.youngs_modulus; with the line at rest and default settings, no setting."""
    sc = load_scenario_dict({"solver": {"ds": 0.1}})
    sim = build_simulator(sc)
    failure = SolverFailure("step not solved", 0.0, 1e-6, "budget")
    assert diagnose(sc, sim, failure).startswith("no setting stands out")
    # lambda = sqrt(EJ / T): at 0.889 mm EJ = 3.07e-5 N m^2; T = 1e4 N gives 5.5e-5 m,
    # spread over 0.1 / (12 x 5.5e-5) = 150 intervals of 0.1 m
    sim.y[:, F1] = 1e4
    text = diagnose(sc, sim, failure)
    assert text.startswith("line.youngs_modulus:") and "solver.ds" in text
    spread = float(text.split(" over ")[1].split(" of ")[0])
    assert spread > UNRESOLVED_BENDING and spread == pytest.approx(150.0, rel=0.02)
