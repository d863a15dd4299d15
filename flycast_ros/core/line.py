"""Fly line taper and the physical constants of a cast (paper section 2, Tables 1 and 2).

A line is described by its sections listed from the front (the fly end) backwards; the
diameter varies linearly inside a section. A cast uses the first ``length`` metres of the
line from its front, so arc length s = 0 at the rod tip is ``length`` metres from the front.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class Section:
    """A piece of the taper ``length_m`` long, diameter linear from ``d_front_m`` to ``d_back_m``"""

    length_m: float
    d_front_m: float
    d_back_m: float


# Table 1, line DT-5-F (double taper, 5 weight, floating), listed from the front.
DT_5_F: tuple[Section, ...] = (
    Section(0.152, 0.889e-3, 0.889e-3),  # tip
    Section(1.78, 0.889e-3, 1.041e-3),  # front taper
    Section(23.88, 1.041e-3, 1.041e-3),  # belly
    Section(1.78, 1.041e-3, 0.889e-3),  # rear taper
    Section(0.152, 0.889e-3, 0.889e-3),  # tip
)

PRESETS: dict[str, tuple[Section, ...]] = {"DT-5-F": DT_5_F}


def diameter_from_front(sections: tuple[Section, ...], u_m: np.ndarray) -> np.ndarray:
    """Diameter (m) at distances ``u_m`` (shape [n]) from the line's front (fly end)."""
    lengths = np.array([sec.length_m for sec in sections])
    edges = np.concatenate(([0.0], np.cumsum(lengths)))
    d_knots = np.empty(2 * len(sections))
    u_knots = np.empty(2 * len(sections))
    u_knots[0::2], u_knots[1::2] = edges[:-1], edges[1:]
    d_knots[0::2] = [sec.d_front_m for sec in sections]
    d_knots[1::2] = [sec.d_back_m for sec in sections]
    return np.interp(u_m, u_knots, d_knots)


@dataclass(frozen=True)
class Environment:
    """Air and gravity; ``drag`` and ``gravity`` switch each effect off (Figures 10-12)."""

    air_density: float = 1.29  # kg/m^3, Table 2
    g: float = 9.81  # m/s^2, Table 2
    drag: bool = True
    gravity: bool = True

    @property
    def g_effective(self) -> float:
        """Gravitational acceleration used by the model (0 when gravity is off), m/s^2."""
        return self.g if self.gravity else 0.0

    @property
    def rho_air_drag(self) -> float:
        """Air density seen by the drag terms (0 when drag is off), kg/m^3."""
        return self.air_density if self.drag else 0.0


@dataclass(frozen=True)
class LineMaterial:
    """Material and drag data of the line (Table 2, with the notes' Cdn/Cdt swap corrected)."""

    youngs_modulus: float = 1.0e9  # Pa (exponent inferred, see READING-NOTES)
    density: float = 1.158e3  # kg/m^3
    drag_normal: float = 1.0  # Cdn, on D ds
    drag_tangential: float = 0.01  # Cdt, on pi D ds


@dataclass(frozen=True)
class Fly:
    """A point mass with drag at s = l (eqs. 39-41). mass 0 and drag 0 make the end free."""

    mass: float = 7.5e-5  # kg, size 12 dry fly
    drag_coefficient: float = 1.0  # Cdf
    radius: float = 0.0075  # m

    def gamma(self, rho_air: float) -> float:
        """Fly drag factor Gamma_f = 1/2 rho_a A_f Cdf, A_f = pi r_f^2 (kg/m)."""
        return 0.5 * rho_air * np.pi * self.radius**2 * self.drag_coefficient


NO_FLY = Fly(mass=0.0, drag_coefficient=0.0, radius=0.0)


@dataclass(frozen=True)
class LineGrid:
    """Section properties sampled on the points s_0 = 0 < s_1 < ... < s_N = l (s = 0 rod tip,
    s = l fly): uniformly, s_j = j ds, from :func:`make_grid`; graded, from :func:`grid_on`.

    Every array has shape [nn] with nn = N + 1. ``points_per_interval`` grid spacings make one
    interval of the discretisation in s (2: every other point is a midpoint, for
    Hermite-Simpson collocation, which lies halfway along its interval).
    """

    s: np.ndarray  # arc length from the rod tip, m
    diameter: np.ndarray  # D, m
    area: np.ndarray  # A = pi D^2 / 4, m^2
    mass_per_length: np.ndarray  # rho_l A, kg/m
    rotary_inertia: np.ndarray  # I = rho_l J, kg m (eq. 16)
    bending_stiffness: np.ndarray  # E J, N m^2 (eq. 19-20)
    bending_stiffness_ds: np.ndarray  # (E J)' = E pi D^3 D' / 16, N m
    points_per_interval: int = 1

    @cached_property
    def uniform(self) -> bool:
        """Whether the points are evenly spaced (to round-off)."""
        gaps = np.diff(self.s)
        return bool(np.ptp(gaps) <= 1e-9 * gaps.mean())

    @property
    def ds(self) -> float:
        """Spacing of the points (m) of a uniform grid; ValueError for a graded one (the box
        solvers that march or band at one spacing need a uniform grid)."""
        if not self.uniform:
            raise ValueError("this grid's spacing varies: ds is defined on uniform grids only")
        return float(self.s[1] - self.s[0])

    @cached_property
    def intervals(self) -> np.ndarray:
        """Lengths (m) [(nn - 1) / points_per_interval] of the discretisation's intervals, each
        ``points_per_interval`` grid spacings (on a uniform grid all ``points_per_interval``
        ds, exactly as before graded grids existed)."""
        per = self.points_per_interval
        n = (self.s.shape[0] - 1) // per
        if self.uniform:
            return np.full(n, per * self.ds)
        return self.s[per::per] - self.s[:-per:per]

    @property
    def length(self) -> float:
        """Line length l, m."""
        return float(self.s[-1])


def make_grid(
    sections: tuple[Section, ...],
    length_m: float,
    ds_m: float,
    material: LineMaterial,
    points_per_interval: int = 1,
) -> LineGrid:
    """Sample the front ``length_m`` of the line on a uniform grid of intervals no longer than
    ``ds_m``, each with ``points_per_interval`` grid spacings (2: a point at every interval's
    midpoint, for Hermite-Simpson collocation)."""
    n_intervals = max(2, int(np.ceil(length_m / ds_m - 1e-9))) * points_per_interval
    s = np.linspace(0.0, length_m, n_intervals + 1)
    return grid_on(sections, length_m, s, material, points_per_interval)


def grid_on(
    sections: tuple[Section, ...],
    length_m: float,
    s: np.ndarray,
    material: LineMaterial,
    points_per_interval: int = 1,
) -> LineGrid:
    """The front ``length_m`` of the line sampled at the points ``s`` [nn] (m from the rod
    tip, increasing from 0 to ``length_m``), each interval of ``points_per_interval`` of them
    (2: the middle one at the interval's midpoint, for Hermite-Simpson collocation)."""
    s = np.asarray(s, dtype=float)
    if s[0] != 0.0 or abs(s[-1] - length_m) > 1e-12 * length_m or np.any(np.diff(s) <= 0):
        raise ValueError("grid points must increase from 0 to the line's length")
    if points_per_interval not in (1, 2):
        raise ValueError(f"points_per_interval must be 1 or 2, not {points_per_interval}")
    if (s.shape[0] - 1) % points_per_interval:
        raise ValueError(f"{s.shape[0]} points do not make intervals of {points_per_interval}")
    if points_per_interval == 2 and np.any(
        np.abs(s[1::2] - 0.5 * (s[:-2:2] + s[2::2])) > 1e-9 * (s[2::2] - s[:-2:2])
    ):
        raise ValueError("every interval's middle point must lie halfway along it")
    u = length_m - s  # distance from the front
    diameter = diameter_from_front(sections, u)
    eps = 1e-9 * length_m
    d_slope_u = (
        diameter_from_front(sections, u + eps) - diameter_from_front(sections, u - eps)
    ) / (2 * eps)
    d_slope_s = -d_slope_u  # dD/ds = -dD/du
    area = np.pi * diameter**2 / 4
    second_moment = np.pi * diameter**4 / 64  # J(s)
    return LineGrid(
        s=s,
        diameter=diameter,
        area=area,
        mass_per_length=material.density * area,
        rotary_inertia=material.density * second_moment,
        bending_stiffness=material.youngs_modulus * second_moment,
        bending_stiffness_ds=material.youngs_modulus * np.pi * diameter**3 * d_slope_s / 16,
        points_per_interval=points_per_interval,
    )
