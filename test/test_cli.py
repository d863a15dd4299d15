"""The offline command ``flycast_sim``."""

import numpy as np

from flycast_ros.cli.sim import main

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


def test_flycast_sim_names_the_bad_key(tmp_path, capsys):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text("fly: {mass: -1}\n")
    assert main([str(scenario), "--out", str(tmp_path / "r.npz")]) == 2
    assert "fly.mass" in capsys.readouterr().err
