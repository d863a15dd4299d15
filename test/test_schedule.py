"""Time-step schedules: the paper's transition (67) and the adaptive controller."""

import numpy as np
import pytest

from flycast_ros.config.scenario import build_simulator, load_scenario_dict
from flycast_ros.core.schedule import PaperSchedule


def test_paper_schedule_is_fine_from_tau_and_coarse_far_before():
    sched = PaperSchedule(dt_coarse=0.0075, dt_fine=0.0002, a=20.0, tau=0.45)
    still = None
    assert sched.propose(0.45, still) == pytest.approx(0.0002)
    assert (
        sched.propose(0.8, still) == 0.0002
    )  # "as well as the propagation of the loop thereafter"
    for t in np.linspace(0.0, 0.44, 45):
        dt = sched.propose(float(t), still)
        assert 0.0002 <= dt <= 0.0075
        # sinc^2 <= 1 / (a |t - tau|)^2: the step is within that fraction of the coarse one
        assert 0.0075 - dt <= (0.0075 - 0.0002) / (20.0 * (0.45 - t)) ** 2 + 1e-15


def _benchmark(**schedule):
    return load_scenario_dict(
        {"solver": {"ds": 0.05}, "schedule": {"type": "adaptive", **schedule}, "duration": 0.7}
    )


def test_adaptive_schedule_goes_fine_on_the_stop_and_coarse_in_the_stroke():
    """No prior knowledge of the stop: the rod-tip limit keeps every step's tip-velocity change
    within max_tip_dv (unless already at dt_fine), and the steady stroke runs at dt_coarse."""
    sc = _benchmark(max_tip_dv=1.0)
    sim = build_simulator(sc)
    reports = sim.advance_to(0.7, sc.rod_tip)
    t_end = np.array([r.t for r in reports])
    dt = np.array([r.dt for r in reports])
    t_start = t_end - dt
    dv = np.array(
        [
            np.linalg.norm(sc.rod_tip.velocity(a + d) - sc.rod_tip.velocity(a))
            for a, d in zip(t_start, dt, strict=True)
        ]
    )
    at_fine = dt <= 0.0002 * (1 + 1e-9)
    assert np.all((dv <= 1.0 + 1e-9) | at_fine)
    stroke = (t_start > 0.05) & (t_end < 0.3)
    assert dt[stroke].max() == pytest.approx(0.0075)
    # around the peak deceleration (0.57-0.63 s) the tip decelerates at >= 209 m/s^2, so the
    # rod-tip limit alone bounds the step by max_tip_dv / 209 m/s^2 = 4.8 ms
    stop = (t_start >= 0.57) & (t_end <= 0.63)
    assert dt[stop].max() <= 1.0 / 209.0
    assert all(r.retries == 0 or r.dt < 0.0075 for r in reports)


def test_adaptive_schedule_returns_to_coarse_when_the_line_is_quiet():
    """A line hanging still: the error estimate is ~0, so the step grows from fine to coarse."""
    sc = load_scenario_dict(
        {
            "initial": {"angle_deg": -90.0},
            "rod_tip": {"type": "still"},
            "solver": {"ds": 0.05},
            "schedule": {"type": "adaptive"},
        }  # fmt: skip
    )
    sim = build_simulator(sc)
    reports = sim.advance_to(0.2, sc.rod_tip)
    assert reports[0].dt == pytest.approx(0.0002)
    assert reports[-2].dt == pytest.approx(0.0075)
    growth = np.array([b.dt / a.dt for a, b in zip(reports[:-2], reports[1:-1], strict=True)])
    assert np.all(growth <= 1.5 + 1e-9)


def _predictor_difference(time_scheme: str, dt: float) -> float:
    """The adaptive schedule's error estimate, the predictor's theta difference (rad), of
    the step that ends at 0.3 s of the stroke (2 m line, ds 0.05 m, fixed steps before)."""
    sc = load_scenario_dict({
        "line": {"length": 2.0},
        "solver": {"ds": 0.05, "discretisation": "box", "time_scheme": time_scheme,
                   "rho_infinity": 0.5, "tolerance": 1e-10},
        "schedule": {"type": "fixed", "dt": dt},
    })  # fmt: skip
    sim = build_simulator(sc)
    sim.advance_to(0.3 - dt, sc.rod_tip)
    return sim.step(sc.rod_tip, 0.3).theta_error


@pytest.mark.parametrize("time_scheme", ["bdf2", "generalized_alpha"])
def test_the_error_estimate_is_a_local_error_of_third_order(time_scheme):
    """The schedule's estimate compares the Taylor predictor with the solved step: for a
    second-order scheme an O(dt^3) local quantity, so halving dt divides it by about 8.
    Generalised-alpha solves inside the step, and its predictor must be the same blend of now
    and the step's end as the solved level; the Taylor value at t + alpha_f dt instead leaves
    an O(dt^2) term of theta_tt. Measured from 1 to 0.5 ms: observed order 2.6 for both
    schemes (still pre-asymptotic on this stroke), 1.8 with that Taylor value; asked: above
    2.3, which an O(dt^2) estimate cannot reach."""
    coarse, fine = (_predictor_difference(time_scheme, dt) for dt in (1e-3, 5e-4))
    assert np.log2(coarse / fine) > 2.3, (coarse, fine)
