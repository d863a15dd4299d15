"""Prescribed rod-tip motions, in REP-103 (x forward = direction of the forward cast, z up).

The paper's rod-tip path was estimated from video and is not tabulated (section 4.3). The
parametric stroke here has the features it describes: from rest, a straight horizontal
stroke whose speed rises smoothly to ``peak_speed`` at ``stroke_time``, then an abrupt stop
in ``stop_time`` during which the tip dips below horizontal, then the tip held still.

Speed (m/s), with tau = (t - stroke_time) / stop_time:

- stroke, 0 <= t <= stroke_time:  u = peak_speed (t / stroke_time)^n   (n = ``exponent``;
  tip travel in the stroke = peak_speed * stroke_time / (n + 1))
- stop, 0 <= tau <= 1:  u = peak_speed (1 + cos(pi tau)) / 2  (``stop_profile: cosine``)
  or u = peak_speed (1 - tau)  (``stop_profile: linear``)
- held: u = 0.

Direction: horizontal forward in the stroke; during the stop the velocity points
``phi`` below horizontal, (vx, vz) = u (cos phi, -sin phi), with

- ``dip: linear``  phi = dip_angle (the path kinks down into a straight dip: path 1),
- ``dip: rounded`` phi = dip_angle * tau (the path bends down smoothly: path 2).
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
    exponent: float = 3.0
    stop_time: float = 0.08  # s
    dip_angle_deg: float = 10.0
    dip: str = "rounded"  # or "linear"
    stop_profile: str = "cosine"  # or "linear"

    def __post_init__(self) -> None:
        self._build_position(self.stroke_time + self.stop_time)

    def speed(self, t: float) -> float:
        """Speed along the path, m/s."""
        if t <= 0.0:
            return 0.0
        if t <= self.stroke_time:
            return self.peak_speed * (t / self.stroke_time) ** self.exponent
        tau = (t - self.stroke_time) / self.stop_time
        if tau >= 1.0:
            return 0.0
        if self.stop_profile == "linear":
            return self.peak_speed * (1.0 - tau)
        return self.peak_speed * 0.5 * (1.0 + np.cos(np.pi * tau))

    def velocity(self, t: float) -> np.ndarray:
        """[vx, vz] m/s."""
        u = self.speed(t)
        if t <= self.stroke_time:
            return np.array([u, 0.0])
        tau = min(1.0, (t - self.stroke_time) / self.stop_time)
        phi = np.radians(self.dip_angle_deg) * (tau if self.dip == "rounded" else 1.0)
        return u * np.array([np.cos(phi), -np.sin(phi)])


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
