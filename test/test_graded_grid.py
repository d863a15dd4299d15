"""Graded grids (points unevenly spaced in s) and carrying a line's state from grid to grid."""

import dataclasses

import numpy as np
import pytest

from flycast_ros.config.scenario import build_simulator, load_scenario_dict
from flycast_ros.core.line import LineMaterial, grid_on
from flycast_ros.core.model import LineModel
from flycast_ros.core.simulation import Simulator

LINE_2M = {"preset": None, "sections": [[2.0, 1.0e-3, 1.0e-3]], "length": 2.0}
TAPER = {"sections": [[2.0, 0.8e-3, 1.2e-3]]}  # properties that vary smoothly along s


def _scenario(ds: float, duration: float = 0.4, method: str = "block",
              discretisation: str = "hermite_simpson", time_scheme: str = "newmark",
              **line):  # fmt: skip
    if method != "block":
        discretisation = "box"
    return load_scenario_dict({
        "duration": duration,
        "line": {**LINE_2M, **line},
        "solver": {"ds": ds, "tolerance": 1e-10, "method": method,
                   "discretisation": discretisation, "time_scheme": time_scheme},
        "schedule": {"type": "fixed", "dt": 1e-3},
    })  # fmt: skip


def _graded_nodes(n_intervals: int, length: float) -> np.ndarray:
    """Nodes [n + 1] on s = l g(u), g(u) = u + 0.3 sin(pi u) / pi: intervals 1.9x longer in
    the middle than at the ends, the same map at every n."""
    u = np.linspace(0.0, 1.0, n_intervals + 1)
    nodes = length * (u + 0.3 * np.sin(np.pi * u) / np.pi)
    nodes[-1] = length
    return nodes


def _with_midpoints(nodes: np.ndarray) -> np.ndarray:
    """Hermite-Simpson's points [2 n + 1] of the nodes [n + 1]: a midpoint halfway along each."""
    points = np.empty(2 * nodes.size - 1)
    points[0::2], points[1::2] = nodes, 0.5 * (nodes[1:] + nodes[:-1])
    return points


def _on_points(sim: Simulator, scenario, points: np.ndarray) -> LineModel:
    """The simulator's model on the grid of ``points``."""
    grid = grid_on(scenario.sections, sim.model.grid.length, points, sim.model.material,
                   sim.model.grid.points_per_interval)  # fmt: skip
    return dataclasses.replace(sim.model, grid=grid)


def _fly_at_end(n_intervals: int, graded: bool, discretisation: str) -> np.ndarray:
    """Fly position (x, z) at 0.4 s of the stroke of a 2 m line tapered without kinks, on
    ``n_intervals`` uniform or graded intervals; the line lies straight at rest, so the
    regrid at t = 0 is exact."""
    sc = _scenario(2.0 / n_intervals, discretisation=discretisation, **TAPER)
    sim = build_simulator(sc)
    if graded:
        nodes = _graded_nodes(n_intervals, 2.0)
        sim.regrid(_on_points(sim, sc, _with_midpoints(nodes) if discretisation ==
                              "hermite_simpson" else nodes))  # fmt: skip
    sim.advance_to(0.4, sc.rod_tip)
    snap = sim.snapshot()
    return np.array([snap.x[-1], snap.z[-1]])


@pytest.mark.parametrize(("discretisation", "lowest", "highest", "coarsest"),
                         [("hermite_simpson", 3.0, 5.0, 10), ("box", 1.65, 2.35, 20)])  # fmt: skip
def test_graded_grids_keep_the_discretisations_order(discretisation, lowest, highest, coarsest):
    """Graded grids of n, 2n, 4n intervals against 16n uniform ones (a reference 2^8 or 2^4
    times closer than the finest): the error of the fly's position falls per halving as the
    scheme's order says. Hermite-Simpson (and its positions) measured 3.85 and 4.01 in log2,
    the uniform grids' 3.75 and 3.80; the box scheme within 0.35 of 2, the uniform study's
    bound (test_verification). One length for all intervals (the section properties then
    sampled off their points) does not converge to this line at all (2.6 mm at every n with
    Hermite-Simpson); a midpoint off centre, or an interval's length from its neighbour,
    would cost an order."""
    reference = _fly_at_end(16 * coarsest, False, discretisation)
    errors = [np.hypot(*(_fly_at_end(n, True, discretisation) - reference))
              for n in (coarsest, 2 * coarsest, 4 * coarsest)]  # fmt: skip
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > lowest) & (orders < highest)), (errors, orders)


def _carried(sim: Simulator) -> list[np.ndarray]:
    """Every per-point array the simulator carries from step to step."""
    h = sim.history
    levels = [h] if h.previous is None else [h, h.previous]
    arrays = [sim.y, sim._y_rate, sim._y_curvature, sim._initial_theta]
    for level in levels:
        arrays += [level.theta, level.theta_t, level.theta_tt, level.velocity, level.acceleration]
        if level.theta_rate is not None:
            arrays.append(level.theta_rate)
    return arrays


def _smooth(s: np.ndarray, k: int, columns: int) -> np.ndarray:
    """A smooth function of s [n] for array k: [n] or [n, columns], each column its own."""
    c = np.arange(max(columns, 1))
    values = np.sin((1.3 + 0.4 * k + 0.7 * c) * s[:, None] + 0.5 * k + c)
    return values[:, 0] if columns == 0 else values


@pytest.mark.parametrize("time_scheme", ["generalized_alpha", "bdf2"])
def test_regrid_interpolates_every_carried_array_at_fourth_order(time_scheme):
    """Every carried array (state, guess rates, initial shape, the history's levels: BDF2's
    level before, generalised-alpha's own rate of theta) set to a smooth function of s on
    uniform grids of 0.2, 0.1, 0.05 m intervals, then carried onto one graded grid of 17
    intervals: the largest error falls by more than 2^3.5 per halving of the old spacing (a
    cubic's 2^4; nearest-neighbour interpolation gives 2^1, a quantity left behind no
    convergence at all)."""
    errors = []
    for ds in (0.2, 0.1, 0.05):
        sc = _scenario(ds, time_scheme=time_scheme)
        sim = build_simulator(sc)
        sim.advance_to(0.003, sc.rod_tip)  # a level before the last, and alpha's rate
        s = sim.model.grid.s
        for k, a in enumerate(_carried(sim)):
            a[...] = _smooth(s, k, a.shape[1] if a.ndim == 2 else 0)
        sim.regrid(_on_points(sim, sc, _with_midpoints(_graded_nodes(17, 2.0))))
        s_new = sim.model.grid.s
        carried = _carried(sim)
        assert len(carried) == (14 if time_scheme == "bdf2" else 10)
        errors.append(max(np.abs(a - _smooth(s_new, k, a.shape[1] if a.ndim == 2 else 0)).max()
                          for k, a in enumerate(carried)))  # fmt: skip
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.5), (errors, orders)


def test_regrid_onto_a_graded_superset_and_back_keeps_every_array():
    """Mid-stroke, onto a graded grid with every old point and more (a node 40 % of the way
    along every old spacing), then back: every carried array unchanged to round-off, and the
    next steps the same as without the round trip to the Newton tolerance (1e-10 relative
    change: 1e-8 m)."""
    sc = _scenario(0.1, duration=0.2, time_scheme="bdf2")
    sim, twin = build_simulator(sc), build_simulator(sc)
    sim.advance_to(0.1, sc.rod_tip)
    twin.advance_to(0.1, sc.rod_tip)
    old = sim.model.grid.s
    nodes = np.sort(np.concatenate((old, old[:-1] + 0.4 * np.diff(old))))
    before = [a.copy() for a in _carried(sim)]
    sim.regrid(_on_points(sim, sc, _with_midpoints(nodes)))
    assert not sim.model.grid.uniform and sim.y.shape[0] == 4 * old.size - 3
    sim.regrid(_on_points(sim, sc, old))
    for a, b in zip(_carried(sim), before, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    sim.advance_to(0.12, sc.rod_tip)
    twin.advance_to(0.12, sc.rod_tip)
    a, b = sim.snapshot(), twin.snapshot()
    assert np.max(np.hypot(a.x - b.x, a.z - b.z)) < 1e-8


def test_graded_grids_are_checked_and_refused_where_one_spacing_is_assumed():
    sc = _scenario(0.1)
    sim = build_simulator(sc)
    material = sim.model.material
    with pytest.raises(ValueError, match="increase from 0"):
        grid_on(sc.sections, 2.0, [0.0, 1.5, 1.0], material)
    with pytest.raises(ValueError, match="halfway"):
        grid_on(sc.sections, 2.0, [0.0, 0.2, 1.0, 1.5, 2.0], material, 2)
    with pytest.raises(ValueError, match="intervals of 2"):
        grid_on(sc.sections, 2.0, [0.0, 1.0, 1.5, 2.0], material, 2)
    with pytest.raises(ValueError, match="1 or 2"):
        grid_on(sc.sections, 2.0, np.linspace(0.0, 2.0, 7), material, 3)
    graded = _on_points(sim, sc, _with_midpoints(_graded_nodes(10, 2.0)))
    assert not graded.grid.uniform
    with pytest.raises(ValueError, match="uniform grids only"):
        _ = graded.grid.ds
    shorter = _scenario(0.1, length=1.5)
    with pytest.raises(ValueError, match="same line"):
        sim.regrid(_on_points(build_simulator(shorter), shorter, np.linspace(0.0, 1.5, 31)))
    stiffer = dataclasses.replace(graded, material=LineMaterial(youngs_modulus=2e9))
    with pytest.raises(ValueError, match="same line"):
        sim.regrid(stiffer)
    box = _scenario(0.1, method="banded")
    banded = build_simulator(box)
    banded.advance_to(0.01, box.rod_tip)
    y = banded.y.copy()
    with pytest.raises(ValueError, match="banded solver needs a uniform grid"):
        banded.regrid(_on_points(banded, box, _graded_nodes(20, 2.0)))
    assert banded.model.grid.uniform and np.array_equal(banded.y, y)
