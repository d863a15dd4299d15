"""The shooting solver (the paper's algorithm with suppression) against the banded solver.

Both solve the same discrete equations (box scheme in s, rod-tip and fly conditions) by
Newton from the same guess with the same damping and the same stopping rule, so they must
give the same answer to the Newton tolerance. Tolerance used below, per node and component i:

    |y_shoot - y_banded| <= 2 tol (|y_banded| + floor_i)

Derivation: each solver stops when its last correction d satisfies
|d_i| < tol (|y_i| + floor_i) (eq. 66, guarded, ``relative_change``). Newton converges
quadratically, so the error left after the last correction is much smaller than that
correction, and each answer lies within tol (|y_i| + floor_i) of the exact discrete solution
y^ (to first order in tol); the two answers are therefore within twice that of each other.
The linear solves themselves differ only by round-off (checked separately on a first Newton
step), so in practice the agreement is ~1e-14, far inside the bound.

The cast steps are real: the benchmark cast (DT-5-F, 5 m, Table 2 data, the parametric
stroke) stepped with the banded solver; the arguments of the solver call that took the
step after t = 0.3 s (mid stroke) and after t = 0.52 s (in the stop) are recorded.
"""

import math

import numpy as np
import pytest

from flycast_ros.core.line import DT_5_F, Environment, Fly, LineMaterial, make_grid
from flycast_ros.core.model import LineModel
from flycast_ros.core.rod_tip import Stroke
from flycast_ros.core.schedule import AdaptiveSchedule
from flycast_ros.core.simulation import Simulator, rep_to_paper
from flycast_ros.core.solvers.banded import BandedSolver
from flycast_ros.core.solvers.collocation import Box
from flycast_ros.core.solvers.common import NewtonSettings, interval_residual
from flycast_ros.core.solvers.shooting import ShootingSolver
from flycast_ros.core.time_scheme import GeneralizedTrapezoid

EPS = np.finfo(float).eps
STEP_TIMES = (0.3, 0.52)


class RecordingSolver:
    """The banded solver, recording the arguments and result of every call while armed."""

    name = "banded"
    discretisation = Box()

    def __init__(self) -> None:
        self.inner, self.armed = BandedSolver(newton=NEWTON, reuse_factors=False), False
        self.calls = []

    def solve(self, model, td, tip_velocity, y_guess):
        result = self.inner.solve(model, td, tip_velocity, y_guess)
        if self.armed:
            self.calls.append((td, tip_velocity.copy(), y_guess.copy(), result))
        return result


NEWTON = NewtonSettings(tolerance=1e-4)
"""The Newton settings of the solvers compared here (the default tolerance is 1e-3; the
bounds below were set at 1e-4)."""


def _model(ds: float) -> LineModel:
    grid = make_grid(DT_5_F, 5.0, ds, LineMaterial())
    return LineModel(grid, LineMaterial(), Environment(), Fly())


def _record_cast(ds: float) -> dict:
    model = _model(ds)
    recorder = RecordingSolver()
    theta0 = np.full(model.grid.s.shape, np.pi)
    sim = Simulator(model, recorder, GeneralizedTrapezoid(0.6), AdaptiveSchedule(), theta0)
    tip = Stroke()
    steps = {}
    for t in STEP_TIMES:
        sim.advance_to(t, tip)
        history, t_start = sim.history.copy(), sim.time
        recorder.armed, recorder.calls = True, []
        report = sim.step(tip)
        recorder.armed = False
        td, v_tip, guess, result = recorder.calls[-1]  # the accepted attempt
        assert result.converged
        steps[t] = dict(td=td, v=v_tip, guess=guess, banded=result, history=history,
                        t_start=t_start, dt=report.dt, scheme=sim.scheme, tip=tip)  # fmt: skip
    return {"model": model, "steps": steps}


_CASTS: dict = {}


def _cast(ds: float) -> dict:
    if ds not in _CASTS:
        _CASTS[ds] = _record_cast(ds)
    return _CASTS[ds]


def _bound(y_ref: np.ndarray, newton: NewtonSettings) -> np.ndarray:
    """The agreement bound of the module docstring, [nn, 6]."""
    return 2.0 * newton.tolerance * (np.abs(y_ref) + newton.floor_vector())


def _end_residuals(model, y, td, v):
    """Largest |residual| of the box equations, the rod-tip and the fly conditions."""
    box = interval_residual(model, y, td, jacobian=False)
    r0, _ = model.rod_tip_condition(y[0], v)
    rl, _ = model.fly_condition(y[-1], td)
    return float(np.max(np.abs(box))), float(np.max(np.abs(r0))), float(np.max(np.abs(rl)))


@pytest.mark.parametrize("ds", [0.02, 0.0033])
@pytest.mark.parametrize("t", STEP_TIMES)
def test_shooting_equals_banded_on_cast_steps(ds, t):
    cast = _cast(ds)
    model, st = cast["model"], cast["steps"][t]
    solver = ShootingSolver(newton=NEWTON)
    res = solver.solve(model, st["td"], st["v"], st["guess"])
    ref = st["banded"]
    assert res.converged, res.notes
    assert np.all(np.isfinite(res.y))
    assert abs(res.iterations - ref.iterations) <= 1
    diff = np.abs(res.y - ref.y)
    assert np.all(diff <= _bound(ref.y, solver.newton)), diff.max(axis=0)
    # The march kept most of its digits: the design budget of the default spacing.
    assert res.notes["suppression_cond"] < 1e7
    assert res.notes["fly_cond"] < 1e7


@pytest.mark.parametrize("ds", [0.02, 0.0033])
@pytest.mark.parametrize("t", STEP_TIMES)
def test_first_newton_step_is_the_banded_one(ds, t):
    """One linear solve from the same guess: the same correction up to round-off.

    This checks the linear algebra itself, including the rod-tip start (the tip moves at
    both steps, so C0's theta column is not zero). Bound: 1e-9 of the largest correction
    of each component (the march keeps ~16 - log10(cond) digits, cond < 1e7 by design),
    plus a few ulps of y for the final addition y + e.
    """
    cast = _cast(ds)
    model, st = cast["model"], cast["steps"][t]
    one = NewtonSettings(max_iterations=1)
    shoot = ShootingSolver(newton=one).solve(model, st["td"], st["v"], st["guess"])
    band = BandedSolver(newton=one, reuse_factors=False).solve(
        model, st["td"], st["v"], st["guess"]
    )
    assert shoot.iterations == band.iterations == 1
    step = np.abs(band.y - st["guess"]).max(axis=0)
    bound = 1e-9 * step + 8 * EPS * (np.abs(band.y) + one.floor_vector())
    assert np.all(np.abs(shoot.y - band.y) <= bound)


@pytest.mark.parametrize(
    "options",
    [
        {"suppression_spacing_nodes": 1},
        {"suppression_spacing_nodes": 7},
        {"suppression_spacing": 0.15},
        {"homogeneous_limits": (1e-3, 1e-2, 1e2)},
        {"particular_limits": (3.0, 0.1, 0.0)},
    ],
)
def test_suppression_settings_change_the_basis_not_the_answer(options):
    """Suppression is a change of basis of the same affine solution set (Appendix A)."""
    cast = _cast(0.02)
    model, st = cast["model"], cast["steps"][0.52]
    solver = ShootingSolver(newton=NEWTON, **options)
    res = solver.solve(model, st["td"], st["v"], st["guess"])
    assert res.converged, res.notes
    assert np.all(np.abs(res.y - st["banded"].y) <= _bound(st["banded"].y, solver.newton))


def test_spacing_in_metres_and_nodes():
    solver = ShootingSolver()
    assert solver.suppression_spacing == 0.05
    assert solver.spacing_nodes(0.0033) == 15  # rounded down: never wider than asked
    assert solver.spacing_nodes(0.02) == 2
    assert solver.spacing_nodes(0.05) == 1
    assert solver.spacing_nodes(0.1) == 1
    assert ShootingSolver(suppression_spacing_nodes=4).spacing_nodes(0.0033) == 4
    assert ShootingSolver(suppression_spacing=math.inf).spacing_nodes(0.0033) == 0
    with pytest.raises(ValueError):
        ShootingSolver(suppression_spacing=0.0).spacing_nodes(0.01)
    with pytest.raises(ValueError):
        ShootingSolver(suppression_spacing_nodes=0).spacing_nodes(0.01)


@pytest.mark.parametrize("t", STEP_TIMES)
def test_without_suppression_the_fly_conditions_are_lost(t):
    """5 m line, ds = 3.3 mm, suppression off: what happens, as measured.

    The two fast growing modes (Re lambda ~ 130-145 /m here) outgrow the slow one by about
    e^660 over the line. That stays just below the overflow of doubles (e^709), so the march
    stays finite at these steps, but the three homogeneous solutions become numerically
    parallel: ``Cl Y_h(l)`` in (65) has a condition number beyond 1/eps, so beta, and with
    it the fly conditions, are lost. Newton then wanders and does not converge: it runs out
    of iterations or meets a fly-end block that LAPACK finds exactly singular (both seen,
    depending on the step). Even started from the exact discrete solution,
    one iteration throws the line far off (relative change 57-575 measured) and breaks the
    fly conditions (residual 0.07-21 N measured, against 2e-16 N with suppression). With the
    default suppression the same steps converge (first test).
    """
    cast = _cast(0.0033)
    model, st = cast["model"], cast["steps"][t]
    off = ShootingSolver(suppression_spacing=math.inf)
    res = off.solve(model, st["td"], st["v"], st["guess"])
    assert not res.converged
    assert res.notes["reason"] == "budget" or res.notes["reason"].startswith("singular")
    assert res.notes["suppression_points"] == 0
    assert np.all(np.isfinite(res.y))  # no overflow at this time step ...
    assert res.notes["fly_cond"] > 1.0 / EPS  # ... but the fly-end system is singular
    tight = NewtonSettings(tolerance=1e-12, max_iterations=30)  # the discrete solution
    exact = BandedSolver(newton=tight).solve(model, st["td"], st["v"], st["banded"].y).y
    one = NewtonSettings(max_iterations=1)
    lost = ShootingSolver(newton=one, suppression_spacing=math.inf).solve(
        model, st["td"], st["v"], exact
    )
    kept = ShootingSolver(newton=one).solve(model, st["td"], st["v"], exact)
    fly_lost = _end_residuals(model, lost.y, st["td"], st["v"])[2]
    fly_kept = _end_residuals(model, kept.y, st["td"], st["v"])[2]
    assert lost.change > 1.0  # 1e4 times the tolerance, from the exact solution
    assert fly_lost > 1e-3  # N: the fly conditions are lost
    assert kept.change < 1e-10
    assert fly_kept < 1e-12
    assert np.max(np.abs(kept.y - exact)) < 1e-10


def test_overflow_is_reported_not_returned():
    """A finer time step (dt/3 at t = 0.3 s) raises the growth rate ~ sqrt(c): without
    suppression the march then overflows. The solver must say so (converged False,
    reason "non-finite") and return its last finite iterate; with suppression the step
    converges to the banded answer."""
    cast = _cast(0.0033)
    model, st = cast["model"], cast["steps"][0.3]
    dt = st["dt"] / 3
    td = st["scheme"].derivatives(st["history"], dt)
    v = rep_to_paper(np.asarray(st["tip"].velocity(st["t_start"] + dt), dtype=float))
    guess = st["guess"]
    res = ShootingSolver(suppression_spacing=math.inf).solve(model, td, v, guess)
    assert not res.converged
    assert res.notes["reason"] == "non-finite"
    assert np.all(np.isfinite(res.y))
    ref = BandedSolver(newton=NEWTON, reuse_factors=False).solve(model, td, v, guess)
    solver = ShootingSolver(newton=NEWTON)
    good = solver.solve(model, td, v, guess)
    assert ref.converged and good.converged
    assert np.all(np.abs(good.y - ref.y) <= _bound(ref.y, solver.newton))


def test_simulator_steps_alike_with_either_solver():
    """A few steps of the cast from rest at ds = 0.02: same step sizes, same iterations,
    same states. Per step the solvers differ by round-off only (see above), far below the
    bound, so the schedule takes the same decisions and the bound holds after each step."""
    model = _model(0.02)
    theta0 = np.full(model.grid.s.shape, np.pi)
    sims = [
        Simulator(model, solver, GeneralizedTrapezoid(0.6), AdaptiveSchedule(), theta0)
        for solver in (
            BandedSolver(newton=NEWTON, reuse_factors=False),
            ShootingSolver(newton=NEWTON),
        )
    ]
    tip = Stroke()
    newton = NEWTON
    for _ in range(15):
        banded, shooting = (sim.step(tip) for sim in sims)
        assert (shooting.dt, shooting.iterations) == (banded.dt, banded.iterations)
        assert np.all(np.abs(sims[1].y - sims[0].y) <= _bound(sims[0].y, newton))
