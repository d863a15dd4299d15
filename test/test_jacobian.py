"""The Newton matrices are the derivatives of the residuals (a missing or stale Jacobian
entry would still converge, slowly, and go unnoticed)."""

import numpy as np
import pytest

from flycast_ros.config.scenario import build_simulator, load_scenario_dict
from flycast_ros.core.solvers.banded import BandedSolver
from flycast_ros.core.solvers.block import BlockSolver
from flycast_ros.core.solvers.common import NewtonSettings, relative_change


def _state_after_stop():
    sc = load_scenario_dict({"solver": {"ds": 0.05}, "duration": 0.6})
    sim = build_simulator(sc)
    sim.advance_to(0.55, sc.rod_tip)
    td = sim._step_scheme().derivatives(sim.history, 2e-4)
    rng = np.random.default_rng(1)
    y = sim.y + 1e-3 * rng.standard_normal(sim.y.shape)
    return sim.model, td, y


def test_rhs_jacobian_matches_central_differences():
    """Central differences with step h err by O(h^2 |F'''|): with h = 1e-6 (relative) the
    agreement is ~1e-9 of the entries' scale, far below any real mistake."""
    model, td, y = _state_after_stop()
    F, J = model.rhs(y, td)
    for k in range(6):
        h = 1e-6 * max(1.0, np.max(np.abs(y[:, k])))
        yp, ym = y.copy(), y.copy()
        yp[:, k] += h
        ym[:, k] -= h
        fd = (model.rhs(yp, td, jacobian=False) - model.rhs(ym, td, jacobian=False)) / (2 * h)
        scale = np.max(np.abs(J[:, :, k])) + 1.0
        assert np.max(np.abs(fd - J[:, :, k])) < 1e-6 * scale, f"column {k}"


def test_end_condition_jacobians_match_central_differences():
    model, td, y = _state_after_stop()
    v_tip = np.array([0.3, -5.0])
    for cond, args, row in (
        (model.rod_tip_condition, (v_tip,), 0),
        (model.fly_condition, (td,), -1),
    ):
        _, C = cond(y[row], *args)
        for k in range(6):
            e = np.zeros(6)
            e[k] = 1e-7
            fd = (cond(y[row] + e, *args)[0] - cond(y[row] - e, *args)[0]) / 2e-7
            np.testing.assert_allclose(fd, C[:, k], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("solver_class", [BandedSolver, BlockSolver])
def test_newton_converges_quadratically(solver_class):
    """With the exact Jacobian the relative error squares at each iteration (times a
    constant); a wrong band entry would make the convergence linear. Errors against the
    converged solution are read by running the solver with 1, 2, 3 iterations from the same
    perturbed guess, factorising at every iterate (no reuse: that is linear by design)."""
    model, td, y = _state_after_stop()
    v_tip = np.array([0.0, 0.0])
    exact = solver_class(newton=NewtonSettings(tolerance=1e-11, max_iterations=30))
    solution = exact.solve(model, td, v_tip, y)
    assert solution.converged
    rng = np.random.default_rng(2)
    guess = solution.y * (1 + 1e-3 * rng.standard_normal(y.shape))
    floors = NewtonSettings().floor_vector()
    errors = [relative_change(guess, solution.y, floors)]
    for n in (1, 2, 3):
        solver = solver_class(
            newton=NewtonSettings(tolerance=0.0, max_iterations=n), reuse_factors=False
        )
        errors.append(relative_change(solver.solve(model, td, v_tip, guess).y, solution.y, floors))
    print("relative errors", errors)
    # Newton's order is 2, a wrong Jacobian's is 1: require an observed order above 1.5 once
    # the error is small (from the second iteration on), until round-off (1e-11) is reached
    assert errors[2] < errors[1] ** 1.5
    assert errors[3] < max(errors[2] ** 1.5, 1e-11)
