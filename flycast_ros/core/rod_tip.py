"""Prescribed rod-tip motions, in REP-103 (x forward = direction of the forward cast, z up).

The paper's rod-tip path was estimated from video and is not tabulated (section 4.3). The
parametric stroke here has the features it describes: from rest, a straight horizontal
stroke whose speed rises smoothly to ``peak_speed`` at ``stroke_time``, then an abrupt stop
in ``stop_time`` (the paper's phase 2, about 0.5 to 0.7 s) during which the tip dips below
horizontal, then the tip held still. Velocity and acceleration are continuous: a jump in
the acceleration would make the scheme's discrete acceleration ring (factor -beta a step).

Speed (m/s), with x = t / stroke_time and tau = (t - stroke_time) / stop_time:

- stroke, 0 <= x <= 1: u = peak_speed x^n ((n + 1) - n x), n = ``exponent``; zero
  acceleration at both ends, tip travel in the stroke = 2 peak_speed stroke_time / (n + 2);
- stop, 0 <= tau <= 1: u = peak_speed (1 + cos(pi tau)) / 2;
- held: u = 0.

Direction: horizontal forward in the stroke; in the stop the velocity points phi below
horizontal, (vx, vz) = u (cos phi, -sin phi), with phi = dip_angle S(min(1, tau / f)),
S(q) = 3 q^2 - 2 q^3, f = ``dip_turn_fraction``. A small f turns the tip down early and then
keeps a straight dip (the paper's path 1, "nearly linear"); f = 1 turns it down gradually
through the whole stop (path 2, "rounded").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


class RodTipMotion(Protocol):
    """Anything that gives the rod tip's velocity [vx, vz] (m/s, REP-103) at time t (s)."""

    def velocity(self, t: float) -> np.ndarray: ...


class _Integrated:
    """Position from velocity by fine trapezoidal quadrature (exact enough for plots and bags)."""

    _dt_quad = 1e-4  # s

    def _build_position(self, t_end: float) -> None:
        t = np.arange(0.0, t_end + 2 * self._dt_quad, self._dt_quad)
        v = np.array([self.velocity(ti) for ti in t])
        steps = 0.5 * (v[1:] + v[:-1]) * self._dt_quad
        self._t_quad = t
        self._x_quad = np.vstack((np.zeros((1, 2)), np.cumsum(steps, axis=0)))

    def position(self, t: float) -> np.ndarray:
        """Rod-tip position [x, z] (m) relative to its start."""
        if t <= self._t_quad[-1]:
            return np.array([np.interp(t, self._t_quad, self._x_quad[:, k]) for k in range(2)])
        return self._x_quad[-1] + (t - self._t_quad[-1]) * self.velocity(self._t_quad[-1])


@dataclass
class Stroke(_Integrated):
    """The parametric forward stroke and stop described in the module docstring."""

    peak_speed: float = 30.0  # m/s
    stroke_time: float = 0.5  # s
    exponent: float = 8.0
    stop_time: float = 0.2  # s
    dip_angle_deg: float = 10.0
    dip_turn_fraction: float = 1.0

    def __post_init__(self) -> None:
        self._build_position(self.stroke_time + self.stop_time)

    def speed(self, t: float) -> float:
        """Speed along the path, m/s."""
        if t <= 0.0:
            return 0.0
        if t <= self.stroke_time:
            x, n = t / self.stroke_time, self.exponent
            return self.peak_speed * x**n * ((n + 1) - n * x)
        tau = (t - self.stroke_time) / self.stop_time
        if tau >= 1.0:
            return 0.0
        return self.peak_speed * 0.5 * (1.0 + np.cos(np.pi * tau))

    def dip(self, t: float) -> float:
        """Angle of the velocity below horizontal, rad."""
        if t <= self.stroke_time:
            return 0.0
        q = min(1.0, (t - self.stroke_time) / (self.stop_time * self.dip_turn_fraction))
        return np.radians(self.dip_angle_deg) * (3 * q * q - 2 * q**3)

    def velocity(self, t: float) -> np.ndarray:
        """[vx, vz] m/s."""
        phi = self.dip(t)
        return self.speed(t) * np.array([np.cos(phi), -np.sin(phi)])


@dataclass
class HeldStill:
    """A rod tip that does not move."""

    def velocity(self, t: float) -> np.ndarray:
        """Always zero."""
        return np.zeros(2)

    def position(self, t: float) -> np.ndarray:
        """Always the start."""
        return np.zeros(2)


@dataclass
class SampledVelocity(_Integrated):
    """Rod-tip velocities sampled at times ``t`` [n] (s): ``v`` [n, 2] (vx, vz), linear in between.

    Outside the sampled interval the rod tip is held still (velocity zero).
    """

    t: np.ndarray
    v: np.ndarray

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.v = np.asarray(self.v, dtype=float)
        self._build_position(float(self.t[-1]))

    def velocity(self, t: float) -> np.ndarray:
        """[vx, vz] m/s, interpolated."""
        if t < self.t[0] or t > self.t[-1]:
            return np.zeros(2)
        return np.array([np.interp(t, self.t, self.v[:, k]) for k in range(2)])
