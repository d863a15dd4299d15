"""The taper (Table 1) and the section properties derived from it."""

import numpy as np
import pytest

from flycast_ros.core.line import DT_5_F, LineMaterial, Section, diameter_from_front, make_grid

GRAIN_KG = 64.79891e-6


def test_dt5f_front_taper_is_linear_between_tip_and_belly():
    u = np.array([0.0, 0.152, 0.152 + 0.89, 0.152 + 1.78, 10.0])
    d = diameter_from_front(DT_5_F, u)
    np.testing.assert_allclose(d, [0.889e-3, 0.889e-3, 0.965e-3, 1.041e-3, 1.041e-3], rtol=1e-12)


def test_dt5f_weighs_as_an_aftma_5_weight():
    """AFTMA: the first 30 ft less the level tip weighs 134-146 grains for a 5 weight."""
    grid = make_grid(DT_5_F, 0.152 + 9.144, 1e-3, LineMaterial())
    front = grid.s[-1] - grid.s  # distance from the front
    mask = front >= 0.152
    mass = np.trapezoid(grid.mass_per_length[mask], grid.s[mask])
    assert 134 <= mass / GRAIN_KG <= 146


def test_grid_properties_follow_the_diameter():
    grid = make_grid(DT_5_F, 5.0, 0.0033, LineMaterial())
    assert grid.s[0] == 0.0 and grid.s[-1] == pytest.approx(5.0)
    assert grid.ds <= 0.0033
    d = grid.diameter
    np.testing.assert_allclose(grid.area, np.pi * d**2 / 4)
    np.testing.assert_allclose(grid.bending_stiffness, 1e9 * np.pi * d**4 / 64)
    np.testing.assert_allclose(grid.rotary_inertia, 1158.0 * np.pi * d**4 / 64)
    # the fly end (s = l) is the line's thin front tip; the rod tip end is in the taper here
    assert d[-1] == pytest.approx(0.889e-3)
    assert d[0] > d[-1]


def test_bending_stiffness_slope_is_the_derivative_of_ej():
    grid = make_grid((Section(2.0, 0.8e-3, 1.2e-3),), 2.0, 0.001, LineMaterial())
    numeric = np.gradient(grid.bending_stiffness, grid.s)
    # EJ is quartic in s: central differences are exact to O(ds^2 * EJ''') in the interior
    np.testing.assert_allclose(grid.bending_stiffness_ds[1:-1], numeric[1:-1], rtol=1e-5)
