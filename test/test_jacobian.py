"""The Newton matrices are the derivatives of the residuals (a missing or stale Jacobian
entry would still converge, slowly, and go unnoticed)."""

import numpy as np
import pytest

from flycast_ros.config.scenario import build_simulator, load_scenario_dict
from flycast_ros.core.model import JACOBIAN_PATTERN
from flycast_ros.core.solvers.banded import BandedSolver
from flycast_ros.core.solvers.block import BlockSolver
from flycast_ros.core.solvers.collocation import (
    _PRODUCT_ENTRIES,
    _PRODUCT_INNER,
    _PRODUCT_START,
    _ROW_COLS,
    _ROW_START,
    DISCRETISATIONS,
)
from flycast_ros.core.solvers.common import NewtonSettings, relative_change


def _state_after_stop(discretisation: str = "box"):
    sc = load_scenario_dict(
        {"solver": {"ds": 0.05, "discretisation": discretisation}, "duration": 0.6}
    )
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


def test_the_sparse_tables_give_every_product_of_the_pattern():
    """Hermite-Simpson's kernels multiply dF/dy only where its pattern has entries: the row
    table lists the pattern, and the product table gives J_m J_j exactly (every other entry
    of the product is zero) for random matrices of the pattern."""
    rows = {(i, int(k)) for i in range(6) for k in _ROW_COLS[_ROW_START[i] : _ROW_START[i + 1]]}
    assert rows == set(JACOBIAN_PATTERN)
    rng = np.random.default_rng(3)
    for _ in range(20):
        jm, jj = np.zeros((6, 6)), np.zeros((6, 6))
        for i, k in JACOBIAN_PATTERN:
            jm[i, k], jj[i, k] = rng.standard_normal(2)
        sparse = np.zeros((6, 6))
        for e, (i, k) in enumerate(_PRODUCT_ENTRIES):
            inner = _PRODUCT_INNER[_PRODUCT_START[e] : _PRODUCT_START[e + 1]]
            sparse[i, k] = sum(jm[i, p] * jj[p, k] for p in inner)
        np.testing.assert_allclose(sparse, jm @ jj, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("discretisation", DISCRETISATIONS.values(), ids=DISCRETISATIONS)
def test_interval_blocks_match_central_differences(discretisation):
    """A_j, B_j are the derivatives of R_j by the nodes j, j + 1 (through the midpoint, for
    Hermite-Simpson), to central differences with a step of 1e-6 relative (error ~1e-9 of
    the entries' scale)."""
    model, td, y = _state_after_stop(discretisation.name)
    n = model.n_nodes
    nn = discretisation.n_nodes(n)
    F, J = np.empty((n, 6)), np.zeros((n, 6, 6))
    R, A, B = np.empty((nn - 1, 6)), np.empty((nn - 1, 6, 6)), np.empty((nn - 1, 6, 6))
    discretisation.system(model, y, td, F, J, R, A, B, True)
    nodes = np.arange(0, n, (n - 1) // (nn - 1))  # the unknowns' rows of y: every point, or even
    moved = nodes[0::2]  # every other node, so each interval sees a change at one of its two
    left_moved = np.arange(nn - 1) % 2 == 0  # interval j's left node is node j
    expected_all = np.where(left_moved[:, None, None], A, B)
    for k in range(6):
        h = 1e-6 * max(1.0, np.max(np.abs(y[:, k])))
        residuals = []
        for sign in (1.0, -1.0):
            yk = y.copy()
            yk[moved, k] += sign * h
            discretisation.system(model, yk, td, F, J, R, A, B, False)  # A, B untouched
            residuals.append(R.copy())
        fd = (residuals[0] - residuals[1]) / (2 * h)
        expected = expected_all[:, :, k]
        scale = np.max(np.abs(expected)) + 1.0
        assert np.max(np.abs(fd - expected)) < 1e-6 * scale, f"column {k}"


@pytest.mark.parametrize(
    ("solver_class", "discretisation"),
    [(BandedSolver, "box"), (BlockSolver, "box"), (BlockSolver, "hermite_simpson")],
)
def test_newton_converges_quadratically(solver_class, discretisation):
    """With the exact Jacobian the relative error squares at each iteration (times a
    constant); a wrong band entry would make the convergence linear. Errors against the
    converged solution are read by running the solver with 1, 2, 3 iterations from the same
    perturbed guess, factorising at every iterate (no reuse: that is linear by design)."""
    model, td, y = _state_after_stop(discretisation)
    block = solver_class is BlockSolver
    disc = {"discretisation": DISCRETISATIONS[discretisation]} if block else {}
    v_tip = np.array([0.0, 0.0])
    exact = solver_class(newton=NewtonSettings(tolerance=1e-11, max_iterations=30), **disc)
    solution = exact.solve(model, td, v_tip, y)
    assert solution.converged
    rng = np.random.default_rng(2)
    guess = solution.y * (1 + 1e-3 * rng.standard_normal(y.shape))
    floors = NewtonSettings().floor_vector()
    errors = [relative_change(guess, solution.y, floors)]
    for n in (1, 2, 3):
        solver = solver_class(
            newton=NewtonSettings(tolerance=0.0, max_iterations=n), reuse_factors=False, **disc
        )
        errors.append(relative_change(solver.solve(model, td, v_tip, guess).y, solution.y, floors))
    print("relative errors", errors)
    # Newton's order is 2, a wrong Jacobian's is 1: require an observed order above 1.5 once
    # the error is small (from the second iteration on), until round-off (1e-11) is reached
    assert errors[2] < errors[1] ** 1.5
    assert errors[3] < max(errors[2] ** 1.5, 1e-11)
