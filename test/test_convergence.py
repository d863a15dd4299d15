"""The loop after the stop converges as ds and dt shrink (benchmark cast, Figure 7 times).

Shapes are compared by the largest distance between two lines matched by arc length. With
three resolutions h, h/2, h/4 the successive differences d1 = |L_h - L_h/2| and
d2 = |L_h/2 - L_h/4| shrink by 2^p for a method of order p; we require at least half the
nominal order (ds: box scheme, p = 2, so d1/d2 >= 2; dt: gamma = 0.6, p = 1, so
d1/d2 >= sqrt 2), which leaves room for the pre-asymptotic coarsest run while still
failing on a result that does not converge (d1/d2 <= 1). docs/results/convergence.md has
the full study, down to ds = 0.005 m and dt_fine = 1e-4 s.
"""

from pathlib import Path

import numpy as np
import pytest

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.cast import run_cast

BENCHMARK = Path(__file__).resolve().parents[1] / "msg_configs" / "benchmark.yaml"
TIMES = (0.65, 0.69, 0.74, 0.80)
T_END = 0.8


def _cast(**overrides):
    over = {"schedule.type": "paper", "duration": T_END, **overrides}
    scenario = load_scenario(BENCHMARK, over)
    return run_cast(build_simulator(scenario), scenario.rod_tip, T_END, 0.01)


def _distance(a, b, t: float) -> float:
    ia, ib = int(np.argmin(np.abs(a.t - t))), int(np.argmin(np.abs(b.t - t)))
    xb, zb = np.interp(a.s, b.s, b.x[ib]), np.interp(a.s, b.s, b.z[ib])
    return float(np.max(np.hypot(a.x[ia] - xb, a.z[ia] - zb)))


@pytest.fixture(scope="module")
def ds_runs():
    """The benchmark at ds = 0.04, 0.02, 0.01 m on the paper's schedule, up to 0.8 s."""
    return [_cast(**{"solver.ds": ds}) for ds in (0.04, 0.02, 0.01)]


def test_line_shape_converges_in_ds(ds_runs):
    runs = ds_runs
    for t in TIMES:
        d1, d2 = _distance(runs[0], runs[1], t), _distance(runs[1], runs[2], t)
        assert d1 / d2 >= 2.0, f"t={t}: differences {d1:.4f} then {d2:.4f} m"
    # inextensible: every node spacing stays ds through the loop's formation
    seg = np.hypot(np.diff(runs[2].x, axis=1), np.diff(runs[2].z, axis=1))
    np.testing.assert_allclose(seg, runs[2].s[1] - runs[2].s[0], rtol=1e-9)


def _checkerboard(y: np.ndarray) -> float:
    """Largest odd-even part of a nodal field [nn] relative to its largest value.

    y - (y_(j-1) + 2 y_j + y_(j+1)) / 4 is the whole amplitude of a mode (-1)^j A, but only
    -ds^2 y'' / 4 for a smooth field.
    """
    part = y[1:-1] - 0.25 * (y[:-2] + 2 * y[1:-1] + y[2:])
    return float(np.max(np.abs(part)) / np.max(np.abs(y)))


@pytest.mark.parametrize("field", ["tension", "shear", "curvature"])
def test_box_scheme_has_no_odd_even_mode(ds_runs, field):
    """The odd-even part shrinks like ds^2 (a smooth field), not staying put as a spurious
    checkerboard mode of the centred box scheme would. Between ds = 0.02 and 0.01 m it must
    at least halve (half the smooth field's order; measured ~4x down to ds = 0.005 m, see
    docs/validation.md)."""
    coarse, fine = ds_runs[1], ds_runs[2]
    for t in (0.55, *TIMES):
        ic, jf = int(np.argmin(np.abs(coarse.t - t))), int(np.argmin(np.abs(fine.t - t)))
        ratio = _checkerboard(getattr(coarse, field)[ic]) / _checkerboard(getattr(fine, field)[jf])
        assert ratio >= 2.0, f"{field} at t={t}: odd-even part shrank only {ratio:.2f}x"


def test_line_shape_converges_in_dt():
    runs = []
    for dt_fine in (8e-4, 4e-4, 2e-4):
        over = {"solver.ds": 0.02, "schedule.dt_fine": dt_fine}
        runs.append(_cast(**over, **{"schedule.dt_coarse": 0.0075 * dt_fine / 2e-4}))
    d1 = max(_distance(runs[0], runs[1], t) for t in TIMES)
    d2 = max(_distance(runs[1], runs[2], t) for t in TIMES)
    assert d1 / d2 >= np.sqrt(2.0), f"largest differences {d1:.4f} then {d2:.4f} m"
