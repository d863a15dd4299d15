"""The time schemes on the scalar test equation z' = lambda z, and generalised-alpha on the line.

On the test equation every scheme's step is a fixed amplification of z (after the first
step, backward Euler, as the simulator starts); its magnitude says how a mode of that
lambda dt is damped per step. Applied here to theta alone (the velocity is held at zero).
"""

import numpy as np
import pytest

from flycast_ros.config.scenario import build_simulator, load_scenario_dict
from flycast_ros.core.time_scheme import BDF2, GeneralizedAlpha, GeneralizedTrapezoid, History


def _amplification(scheme, lam_dt: complex, steps: int = 60) -> complex:
    """theta_n+1 / theta_n after ``steps`` steps of dt = 1 on theta' = lam_dt theta."""
    zero = np.zeros((1, 2), dtype=complex)
    history = History(np.ones(1, dtype=complex), np.zeros(1, dtype=complex),
                      np.zeros(1, dtype=complex), zero, zero)  # fmt: skip
    ratio = 0.0
    for n in range(steps):
        step = GeneralizedTrapezoid(1.0) if n == 0 else scheme
        td = step.derivatives(history, 1.0)
        # the equation at the solved level: theta_t = c theta + omega_const = lam theta
        theta = td.omega_const / (lam_dt - td.c)
        new = step.level_after(history, 1.0, td, theta, zero)
        ratio = new.theta[0] / history.theta[0]
        history = new
    return ratio


def _step_matrix(scheme: GeneralizedAlpha, lam_dt: complex) -> np.ndarray:
    """The 2 x 2 map of one step of dt = 1 on theta' = lam_dt theta, acting on the scheme's
    state (theta, its rate): the step is linear, so its columns are the images of the unit
    states. Its eigenvalues are the amplifications of the scheme's two modes."""
    zero = np.zeros((1, 2), dtype=complex)
    columns = []
    for theta, rate in ((1.0, 0.0), (0.0, 1.0)):
        one = np.array([theta], dtype=complex)
        history = History(one, np.zeros(1, dtype=complex), np.zeros(1, dtype=complex), zero,
                          zero, 1.0, None, np.array([rate], dtype=complex))  # fmt: skip
        td = scheme.derivatives(history, 1.0)
        new = scheme.level_after(history, 1.0, td, td.omega_const / (lam_dt - td.c), zero)
        columns.append([new.theta[0], new.theta_rate[0]])
    return np.array(columns).T


def _spectral_radius(scheme: GeneralizedAlpha, lam_dt: complex) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(_step_matrix(scheme, lam_dt)))))


@pytest.mark.parametrize("rho", [0.0, 0.3, 0.6, 1.0])
def test_generalized_alpha_damps_the_stiffest_modes_by_rho_infinity(rho):
    """The spectral radius -> rho_infinity as lambda dt -> -inf (the definition of the
    parameter). The two modes meet there in a double root, which a finite lambda dt splits by
    O(|lambda dt|^-1/2): 1e-6 at lambda dt = -1e12, so 1e-5 is ample."""
    assert _spectral_radius(GeneralizedAlpha(rho), -1e12) == pytest.approx(rho, abs=1e-5)


@pytest.mark.parametrize("lam_dt", [-0.5, -5.0, 0.3j, 2.0j, -1.0 + 3.0j, -1e3 + 1e3j])
@pytest.mark.parametrize("rho", [0.0, 0.6, 1.0])
def test_generalized_alpha_is_stable_on_the_left_half_plane(rho, lam_dt):
    """A-stability: no mode with Re(lambda) <= 0 grows (round-off allowed on the axis)."""
    assert _spectral_radius(GeneralizedAlpha(rho), lam_dt) <= 1.0 + 1e-12


def test_generalized_alpha_damps_a_slow_oscillation_less_than_bdf2():
    """The reason for the scheme: at omega dt = 0.1 (a mode resolved by 60 steps a period)
    BDF2 loses 1 - |R| = 2.4e-5 per step ((omega dt)^4 / 4), generalised-alpha with rho 0.6
    3.9e-7, 60 times less (the exact amplification is 1; asked: 10 times less); both agree
    with exp(0.1 i) in phase to 1e-3 per step (second order: O(dt^3))."""
    lam_dt = 0.1j
    bdf2, alpha = (
        abs(_amplification(BDF2(), lam_dt)),
        abs(_amplification(GeneralizedAlpha(0.6), lam_dt)),
    )
    assert 1.0 - alpha < 0.1 * (1.0 - bdf2)
    exact = np.exp(lam_dt)
    for scheme in (BDF2(), GeneralizedAlpha(0.6)):
        assert abs(np.angle(_amplification(scheme, lam_dt) / exact)) < 1e-3


def _stroke(time_scheme: dict, dt: float = 5e-4) -> np.ndarray:
    """Line shape (x, z) [2, nn] after 0.3 s of the stroke, a 2 m line, box scheme, fixed dt."""
    sc = load_scenario_dict({
        "line": {"length": 2.0},
        "solver": {"ds": 0.05, "discretisation": "box", "tolerance": 1e-10, **time_scheme},
        "schedule": {"type": "fixed", "dt": dt},
    })  # fmt: skip
    sim = build_simulator(sc)
    sim.advance_to(0.3, sc.rod_tip)
    snap = sim.snapshot()
    return np.array([snap.x, snap.z])


def test_generalized_alpha_with_rho_zero_is_bdf2_on_fixed_steps():
    """rho_infinity = 0 gives alpha_f = 1, alpha_m = 3/2, gamma = 1: BDF2's formula. The two
    solve the same equations to round-off in their coefficients, Newton to 1e-10: 1e-9 m."""
    bdf2 = _stroke({"time_scheme": "bdf2"})
    alpha = _stroke({"time_scheme": "generalized_alpha", "rho_infinity": 0.0})
    assert np.max(np.abs(alpha - bdf2)) < 1e-9
