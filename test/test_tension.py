"""The tension integrator (solver.method tension): the angle form's accelerations against
exact results, its order in s and t, its stability estimate, and its scenario keys.

Exact results, each from constants written here: a straight line spinning about the rod
tip carries the centripetal tension mu Omega^2 integrated beyond each point and does not
bend; a straight uniform beam hinged at one end and free at the other vibrates at
beta_k^2 sqrt(EJ / mu), beta_k l the roots of tan(x) = tanh(x).
"""

import numpy as np
import pytest
from conftest import observed_order
from scipy.integrate import quad

from flycast_ros.config.scenario import (
    ScenarioError,
    build_model,
    build_simulator,
    initial_theta,
    load_scenario_dict,
)
from flycast_ros.core.schedule import FixedSchedule
from flycast_ros.core.simulation import SolverFailure
from flycast_ros.core.solvers.tension import OUT_F1, OUT_THETA_TT, LineOperators, accelerations
from flycast_ros.core.solvers.tension_stepper import TensionSimulator, bending_operator

LENGTH = 2.0  # m
UNIFORM = {"preset": None, "sections": [[LENGTH, 1e-3, 1e-3]], "length": LENGTH}
QUIET = {"gravity": False, "drag": False}
# beta_k l of a beam hinged at one end and free at the other (tan x = tanh x)
HINGED_FREE = (3.926602312, 7.068582745, 10.210176124)


def _scenario(ds: float, **sections) -> dict:
    data = {"duration": 0.4, "line": dict(UNIFORM), "solver": {"ds": ds, "method": "tension"},
            "schedule": {"type": "fixed", "dt": 1e-3}}  # fmt: skip
    for key, value in sections.items():
        data.setdefault(key, {}).update(value)
    return load_scenario_dict(data)


def test_a_spinning_line_carries_the_centripetal_tension():
    """A straight tapered line turning about the rod tip at Omega, no gravity, drag or fly:
    f1(s) = Omega^2 int_s^l mu(u) u du and theta_tt = 0 (the tension equation's -mu omega^2
    term and its boundary conditions; a taper exercises its mu' terms)."""
    taper = {"preset": None, "sections": [[LENGTH, 0.7e-3, 1.3e-3]], "length": LENGTH}
    sc = _scenario(0.02, line=taper, environment=QUIET, fly={"enabled": False})
    model = build_model(sc)
    ops = LineOperators.of(model)
    n, omega = model.n_nodes, 3.0
    out = np.empty((8, n))
    accelerations(np.full(n, 2.0), np.full(n, omega), np.zeros(2), np.zeros(2), np.zeros(n),
                  *ops.arguments(), *ops.scratch(), out)  # fmt: skip

    def mu(u):  # kg/m, the taper's diameter linear from 1.3 mm at s = 0 to 0.7 mm at s = l
        return 1158.0 * np.pi * (1.3e-3 - 0.6e-3 * u / LENGTH) ** 2 / 4

    exact = [omega**2 * quad(lambda u: mu(u) * u, s, LENGTH)[0] for s in model.grid.s]
    np.testing.assert_allclose(out[OUT_F1], exact, rtol=1e-8, atol=1e-12)
    assert np.max(np.abs(out[OUT_THETA_TT])) < 1e-6  # rad/s^2: round-off of 4th differences


def test_bending_operator_has_the_beams_frequencies():
    """The discrete bending operator of a straight uniform line (hinge at the rod tip, free
    end) has eigenvalues -omega_k^2 with omega_k = beta_k^2 sqrt(EJ / mu): the first three
    within 1e-5 relative at 101 points (fourth order; measured 2e-8 ... 1e-6), and one rigid
    rotation about the hinge (omega 0)."""
    sc = _scenario(0.02, environment=QUIET, fly={"enabled": False})
    model = build_model(sc)
    eigenvalues = np.linalg.eigvals(bending_operator(LineOperators.of(model)))
    assert np.max(eigenvalues.real) < 1e-6 * np.max(np.abs(eigenvalues))  # none grows
    omega = np.sort(np.sqrt(np.abs(eigenvalues.real)))
    c = np.sqrt(model.grid.bending_stiffness[0] / model.grid.mass_per_length[0])
    exact = [(b / LENGTH) ** 2 * c for b in HINGED_FREE]
    assert omega[0] < 1e-3 * exact[0]
    np.testing.assert_allclose(omega[1:4], exact, rtol=1e-5)


def _fly_position(ds: float, substep: float | None = None) -> np.ndarray:
    """The fly's position (x, z) at 0.4 s of the stroke of a uniform 2 m line."""
    sc = _scenario(ds)
    model = build_model(sc)
    sim = TensionSimulator(model, FixedSchedule(1e-3), initial_theta(sc, model.grid.s),
                           fixed_substep=substep)  # fmt: skip
    sim.advance_to(0.4, sc.rod_tip)
    snap = sim.snapshot()
    return np.array([snap.x[-1], snap.z[-1]])


def test_step_within_takes_the_scheduled_step_whole_or_none():
    """As the block solver's: the 1 ms step is taken whole once it ends by t_end (then the
    same state as step's), else nothing is done."""
    sc = _scenario(0.1)
    model = build_model(sc)

    def fresh():
        return TensionSimulator(model, FixedSchedule(1e-3), initial_theta(sc, model.grid.s))

    sim, twin = fresh(), fresh()
    theta0 = sim.y[:, 0].copy()
    assert sim.step_within(sc.rod_tip, 0.9e-3) is None
    assert sim.time == 0.0
    np.testing.assert_array_equal(sim.y[:, 0], theta0)
    report = sim.step_within(sc.rod_tip, 1e-3)
    assert report is not None and report.dt == pytest.approx(1e-3)
    twin.step(sc.rod_tip)
    assert sim.time == twin.time
    np.testing.assert_array_equal(sim.y, twin.y)


def test_angle_differences_converge_faster_than_second_order_in_ds():
    """Fourth-order differences: observed order above 3 in x and z over ds 0.02, 0.01,
    0.005 m (measured 3.3 and 3.3, still rising: 2.9 from 0.04 m, the straight start's
    boundary layer at the hinge not yet resolved), which a second-order error (about 2)
    fails. The substeps are short enough that the time error is a thousandth of these."""
    order = observed_order([_fly_position(ds) for ds in (0.02, 0.01, 0.005)])
    assert np.all(order > 3.0), order


def test_velocity_verlet_converges_at_second_order_in_time():
    """Fixed substeps of 200, 100, 50 us at ds 0.1 m: observed order within 0.35 of 2
    (measured 2.01 and 2.00)."""
    order = observed_order([_fly_position(0.1, h) for h in (2e-4, 1e-4, 5e-5)])
    assert np.all(np.abs(order - 2.0) < 0.35), order


@pytest.mark.parametrize(("factor", "stable"), [(0.8, True), (2.0, False)])
def test_the_stability_estimate_bounds_the_substep(factor, stable):
    """The explicit substeps stay bounded at 0.8 of the estimated limit (what the integrator
    steps by) and blow up at twice it: the estimate is within a factor two of the true limit
    (measured 1.35x below it at ds 0.01 m on the stroke)."""
    sc = _scenario(0.01)
    model = build_model(sc)
    estimate = TensionSimulator(model, FixedSchedule(1e-3),
                                initial_theta(sc, model.grid.s)).stable_step()  # fmt: skip
    sim = TensionSimulator(model, FixedSchedule(1e-3), initial_theta(sc, model.grid.s),
                           fixed_substep=factor * estimate)  # fmt: skip
    try:
        sim.advance_to(0.1, sc.rod_tip)
        bounded = bool(np.max(np.abs(sim.history.theta_t)) < 1e4)
    except SolverFailure:
        bounded = False
    assert bounded == stable


def test_scenario_keys_of_the_tension_method():
    """The tension method steps its own discretisation, on fixed or the paper's steps."""
    sim = build_simulator(_scenario(0.1))
    assert isinstance(sim, TensionSimulator)
    assert sim.solver.discretisation.n_nodes(sim.model.n_nodes) == sim.model.n_nodes
    with pytest.raises(ScenarioError, match="solver.discretisation"):
        _scenario(0.1, solver={"discretisation": "box"})
    with pytest.raises(ScenarioError, match="solver.discretisation"):
        load_scenario_dict({"solver": {"discretisation": "angle_differences"}})
    with pytest.raises(ScenarioError, match="schedule.type"):
        _scenario(0.1, schedule={"type": "adaptive"})
