"""Step control: retries on failure, never a non-finite state, frames, landing on output times
and reset."""

import numpy as np
import pytest

from flycast_ros.config.scenario import build_simulator, load_scenario_dict
from flycast_ros.core.offline import run_cast
from flycast_ros.core.schedule import FixedSchedule
from flycast_ros.core.simulation import LANDING_FRACTION, SolverFailure
from flycast_ros.core.solvers.banded import BandedSolver
from flycast_ros.core.solvers.collocation import Box
from flycast_ros.core.solvers.common import SolveResult


class FlakySolver:
    """Fails (or returns NaN as 'converged') for the first ``failures`` calls, then delegates."""

    name = "flaky"
    discretisation = Box()

    def __init__(self, failures: int, nan: bool = False) -> None:
        self.failures, self.nan, self.inner = failures, nan, BandedSolver()

    def solve(self, model, td, tip_velocity, y_guess):
        if self.failures > 0:
            self.failures -= 1
            if self.nan:
                return SolveResult(np.full_like(y_guess, np.nan), True, 1, 0.0)
            return SolveResult(y_guess, False, 12, 1.0, {"reason": "budget"})
        return self.inner.solve(model, td, tip_velocity, y_guess)


def _sim(solver, max_retries=6):
    sc = load_scenario_dict(
        {"solver": {"ds": 0.1, "max_retries": max_retries, "discretisation": "box"}}
    )
    sim = build_simulator(sc)
    sim.solver = solver
    sim.schedule = FixedSchedule(1e-3)
    return sim, sc


@pytest.mark.parametrize("nan", [False, True])
def test_failed_step_is_retried_with_half_the_step(nan):
    sim, sc = _sim(FlakySolver(3, nan=nan))
    report = sim.step(sc.rod_tip)
    assert report.retries == 3
    assert report.dt == pytest.approx(1e-3 / 8)
    assert sim.time == pytest.approx(1e-3 / 8)
    assert np.all(np.isfinite(sim.y))


def test_steps_after_a_failed_one_start_from_the_size_that_worked():
    """The step after a retried one is the size that worked, then each doubles back to the
    schedule's: a violent stretch does not fail every step's first tries again."""
    sim, sc = _sim(FlakySolver(2))
    sizes = [sim.step(sc.rod_tip).dt for _ in range(5)]
    np.testing.assert_allclose(sizes, [2.5e-4, 2.5e-4, 5e-4, 1e-3, 1e-3])
    assert sim.next_dt(sc.rod_tip) == pytest.approx(1e-3)
    sim, sc = _sim(FlakySolver(2))
    sim.step(sc.rod_tip)
    assert sim.next_dt(sc.rod_tip) == pytest.approx(2.5e-4)  # what a live driver waits for
    sim.reset()
    assert sim.next_dt(sc.rod_tip) == pytest.approx(1e-3)
    sim, sc = _sim(FlakySolver(1))  # a step cut short to end on t_max fails once
    sim.step(sc.rod_tip, t_max=2e-5)
    assert sim.next_dt(sc.rod_tip) == pytest.approx(5e-4)  # half the step, not of the cut


def test_step_within_takes_the_scheduled_step_whole_or_none():
    """A live driver's step: taken whole (1 ms here, the schedule's) once it ends by t_end,
    else nothing is done; the step cap after a retried step counts (0.25 ms after two
    halvings), as in :meth:`Simulator.next_dt`."""
    sim, sc = _sim(FlakySolver(0))
    y0 = sim.y.copy()
    assert sim.step_within(sc.rod_tip, 0.9e-3) is None
    assert sim.time == 0.0
    np.testing.assert_array_equal(sim.y, y0)
    report = sim.step_within(sc.rod_tip, 1e-3)
    assert report is not None and report.dt == pytest.approx(1e-3)
    assert sim.time == pytest.approx(1e-3)
    sim, sc = _sim(FlakySolver(2))
    sim.step(sc.rod_tip)  # halved twice: the next step is 0.25 ms
    t = sim.time
    assert sim.step_within(sc.rod_tip, t + 0.2e-3) is None
    assert sim.step_within(sc.rod_tip, t + 0.25e-3).dt == pytest.approx(2.5e-4)


def test_unsolvable_step_raises_and_leaves_the_state_untouched():
    sim, sc = _sim(FlakySolver(100, nan=True), max_retries=3)
    y_before = sim.y.copy()
    with pytest.raises(SolverFailure, match="not solved after 3 retries"):
        sim.step(sc.rod_tip)
    assert sim.time == 0.0
    np.testing.assert_array_equal(sim.y, y_before)


def test_reset_lays_the_line_out_again():
    sc = load_scenario_dict({"solver": {"ds": 0.1}})
    sim = build_simulator(sc)
    start = sim.snapshot()
    sim.advance_to(0.5, sc.rod_tip)
    assert sim.snapshot().x[0] > 1.0  # the stroke carries the rod tip 3 m by 0.5 s
    sim.reset()
    again = sim.snapshot()
    assert sim.time == 0.0
    np.testing.assert_allclose(again.x, start.x)
    np.testing.assert_allclose(again.z, start.z)
    # laid out behind the rod tip: the fly 5 m back along -x
    assert start.x[-1] == pytest.approx(-5.0)


def _still_line(dt: float, ds: float = 2.5):
    """A 5 m line hanging still from a still rod tip, box scheme on a coarse grid (default: two
    intervals), fixed steps of ``dt`` s."""
    sc = load_scenario_dict({
        "initial": {"angle_deg": -90.0},
        "rod_tip": {"type": "still"},
        "solver": {"ds": ds, "discretisation": "box"},
        "schedule": {"type": "fixed", "dt": dt},
    })  # fmt: skip
    return build_simulator(sc), sc


@pytest.mark.parametrize(("dt", "interval"), [(0.01, 0.02), (4e-4, 0.01)])
def test_still_line_runs_a_minute_of_fixed_steps_to_the_end(dt, interval):
    """60 s of fixed steps with frames every ``interval``: simulated time gathers rounding
    error, and before the steps landed on their frames the last step before a frame shrank
    to ~1e-14 s, which no solve survives (the issue's runs failed at 37 s and 16 s). The
    fault is in the time arithmetic, not in the line, so a grid of two intervals does: every
    step is dt to within the landing tolerance, every frame is on its multiple of the
    interval exactly, and the line stays still."""
    sim, sc = _still_line(dt)
    result = run_cast(sim, sc.rod_tip, 60.0, interval)
    assert result.t[-1] == 60.0 and sim.time == 60.0
    np.testing.assert_array_equal(result.t, np.arange(result.t.size) * interval)
    assert result.t.size == round(60.0 / interval) + 1
    assert result.step_dt.size == round(60.0 / dt)
    np.testing.assert_allclose(result.step_dt, dt, rtol=LANDING_FRACTION)
    np.testing.assert_allclose(result.z[-1], -result.s, atol=1e-9)
    assert np.max(np.abs(result.fly_velocity)) < 1e-9


def test_a_step_lands_on_t_max_when_the_remainder_would_be_a_sliver():
    """A step within LANDING_FRACTION of t_max ends on it exactly, stretched; a remainder
    above that is stepped as it is; t_max reached (or a sliver of the last step short of it)
    takes no step."""
    dt = 1e-3
    sim, sc = _still_line(dt)
    sliver = 0.5 * LANDING_FRACTION * dt
    report = sim.step(sc.rod_tip, t_max=dt + sliver)
    assert sim.time == dt + sliver and report.dt == pytest.approx(dt + sliver, rel=1e-12)
    short = 2.0 * LANDING_FRACTION * dt
    t_max = sim.time + dt + short
    sizes = [report.dt for report in sim.advance_to(t_max, sc.rod_tip)]
    assert sim.time == t_max
    np.testing.assert_allclose(sizes, [dt, short], rtol=1e-9)
    # reached: within the fraction of the last step (the short one)
    assert not sim.reached(t_max + 2.0 * LANDING_FRACTION * short)
    assert sim.advance_to(t_max + 0.5 * LANDING_FRACTION * short, sc.rod_tip) == []
    with pytest.raises(ValueError, match="no time left"):
        sim.step(sc.rod_tip, t_max=t_max)
