"""Step control: retries on failure, never a non-finite state, frames and reset."""

import numpy as np
import pytest

from flycast_ros.config.scenario import build_simulator, load_scenario_dict
from flycast_ros.core.schedule import FixedSchedule
from flycast_ros.core.simulation import SolverFailure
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
