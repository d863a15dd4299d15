"""Graded grids (points unevenly spaced in s) and carrying a line's state from grid to grid."""

import dataclasses

import numpy as np
import pytest

from flycast_ros.config.scenario import build_simulator, load_scenario_dict
from flycast_ros.core.line import LineMaterial, grid_on, make_grid
from flycast_ros.core.model import LineModel
from flycast_ros.core.simulation import Simulator

LINE_2M = {"preset": None, "sections": [[2.0, 1.0e-3, 1.0e-3]], "length": 2.0}


def _scenario(ds: float, duration: float = 0.4, method: str = "block", **line):
    discretisation = "hermite_simpson" if method == "block" else "box"
    return load_scenario_dict({
        "duration": duration,
        "line": {**LINE_2M, **line},
        "solver": {"ds": ds, "tolerance": 1e-10, "method": method,
                   "discretisation": discretisation, "time_scheme": "newmark"},
        "schedule": {"type": "fixed", "dt": 1e-3},
    })  # fmt: skip


def _graded_points(n_intervals: int, length: float) -> np.ndarray:
    """Hermite-Simpson points [2 n + 1] on s = l g(u), g(u) = u + 0.3 sin(pi u) / pi: intervals
    1.9x longer in the middle than at the ends, the same map at every n."""
    u = np.linspace(0.0, 1.0, n_intervals + 1)
    nodes = length * (u + 0.3 * np.sin(np.pi * u) / np.pi)
    nodes[-1] = length
    points = np.empty(2 * n_intervals + 1)
    points[0::2], points[1::2] = nodes, 0.5 * (nodes[1:] + nodes[:-1])
    return points


def _on_points(sim: Simulator, scenario, points: np.ndarray) -> LineModel:
    """The simulator's model on the grid of ``points``."""
    grid = grid_on(scenario.sections, sim.model.grid.length, points, sim.model.material,
                   sim.model.grid.points_per_interval)  # fmt: skip
    return dataclasses.replace(sim.model, grid=grid)


TAPER = {"sections": [[2.0, 0.8e-3, 1.2e-3]]}  # properties that vary smoothly along s


def _fly_at_end(n_intervals: int, graded: bool) -> np.ndarray:
    """Fly position (x, z) at 0.4 s of the stroke of a 2 m line tapered without kinks, on
    ``n_intervals`` uniform or graded (:func:`_graded_points`) intervals; the line lies
    straight at rest, so the regrid at t = 0 is exact."""
    sc = _scenario(2.0 / n_intervals, **TAPER)
    sim = build_simulator(sc)
    if graded:
        sim.regrid(_on_points(sim, sc, _graded_points(n_intervals, 2.0)))
    sim.advance_to(0.4, sc.rod_tip)
    snap = sim.snapshot()
    return np.array([snap.x[-1], snap.z[-1]])


def test_hermite_simpson_converges_at_fourth_order_on_a_graded_grid():
    """Graded grids of 10, 20, 40 intervals against 160 uniform ones (a fourth-order
    scheme's reference 256x closer than the finest): the error falls by more than 2^3 per
    halving (measured 3.85 and 4.01 in log2; the uniform grids' 3.75 and 3.80). A scheme
    that lost an order on unequal intervals gives about 2; one that took one length for all
    intervals (the section properties then sampled off their points) does not converge to
    this line at all (2.6 mm at every n)."""
    reference = _fly_at_end(160, graded=False)
    errors = [np.hypot(*(_fly_at_end(n, graded=True) - reference)) for n in (10, 20, 40)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.0), (errors, orders)


def test_regrid_onto_a_finer_grid_and_back_keeps_the_shared_points():
    """Mid-stroke, onto a grid with every old point and more, then back: the state, history
    and initial shape at the old points unchanged to round-off, and the next step the same
    to the Newton tolerance (1e-10 relative change: 1e-8 m)."""
    sc = _scenario(0.1, duration=0.2)
    sim = build_simulator(sc)
    sim.advance_to(0.1, sc.rod_tip)
    twin = build_simulator(sc)
    twin.advance_to(0.1, sc.rod_tip)
    old = sim.model.grid.s
    finer = np.sort(np.concatenate((old, 0.5 * (old[1:] + old[:-1]))))
    finer = np.concatenate((finer, 0.5 * (finer[1:] + finer[:-1])))
    finer.sort()
    state = (sim.y.copy(), sim.history.theta.copy(), sim.history.acceleration.copy())
    sim.regrid(_on_points(sim, sc, finer))
    assert sim.y.shape[0] == 4 * old.size - 3
    sim.regrid(_on_points(sim, sc, old))
    for before, after in zip(state, (sim.y, sim.history.theta, sim.history.acceleration),
                             strict=True):  # fmt: skip
        np.testing.assert_allclose(after, before, rtol=1e-12, atol=1e-12)
    sim.advance_to(0.12, sc.rod_tip)
    twin.advance_to(0.12, sc.rod_tip)
    a, b = sim.snapshot(), twin.snapshot()
    assert np.max(np.hypot(a.x - b.x, a.z - b.z)) < 1e-8


def test_uniform_grids_keep_one_interval_length():
    """Every interval exactly points_per_interval ds, as before graded grids: uniform casts
    are bit for bit what they were."""
    grid = make_grid(_scenario(0.1).sections, 2.0, 0.1, LineMaterial(), 2)
    assert grid.uniform
    assert grid.intervals.shape == (20,)
    assert np.all(grid.intervals == 2 * grid.ds)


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
    graded = _on_points(sim, sc, _graded_points(10, 2.0))
    assert not graded.grid.uniform
    with pytest.raises(ValueError, match="uniform grids only"):
        _ = graded.grid.ds
    shorter = _scenario(0.1, length=1.5)
    with pytest.raises(ValueError, match="cannot take the state"):
        sim.regrid(_on_points(build_simulator(shorter), shorter, np.linspace(0.0, 1.5, 31)))
    box = _scenario(0.1, method="banded")
    banded = build_simulator(box)
    banded.regrid(_on_points(banded, box, np.linspace(0.0, 2.0, 21) ** 1.2 / 2.0**0.2))
    with pytest.raises(ValueError, match="uniform grids only"):
        banded.step(box.rod_tip)
