"""Time stepping of the angle form of the model (:mod:`~flycast_ros.core.solvers.tension`).

Each scheduled step is cut into equal substeps of the velocity Verlet scheme, the angular
velocity predicted to the substep's end for the velocity-dependent forces (drag, the
centripetal tension), with a the accelerations (theta_tt) and h the substep:

    omega_n+1/2 = omega_n + h/2 a_n,    theta_n+1 = theta_n + h omega_n+1/2,
    a_n+1 = a(theta_n+1, 2 (theta_n+1 - theta_n) / h - omega_n, t_n+1),
    omega_n+1 = omega_n+1/2 + h/2 a_n+1,

second order in h, one evaluation of the accelerations (one tension solve) per substep.
Explicit, its substeps must resolve the fastest mode of the discrete line, bending and the
transverse wave the tension carries (:meth:`TensionSimulator.stable_step`). With
``implicit_bending`` the bending part, theta_tt = L theta (linear in theta, a banded
operator on the grid), takes the average-acceleration rule instead, unconditionally stable:
the drift solves (I - h^2/4 L) (theta_n+1 - theta_n) = h omega_n+1/2, a banded system, and
the substeps must resolve only the rest (the tension's transverse wave). Within a scheduled
step the rod tip's velocity is the quadratic through its values at the step's start,
middle and end.

:class:`TensionSimulator` has the interface of :class:`~flycast_ros.core.simulation.
Simulator` that the cast runner, the live node and the benchmarks use.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from flycast_ros.core.line import NO_FLY, Environment, LineMaterial, Section, make_grid
from flycast_ros.core.model import F1, F2, KAPPA, THETA, V1, V2, LineModel
from flycast_ros.core.rod_tip import RodTipMotion
from flycast_ros.core.schedule import StepOutcome
from flycast_ros.core.simulation import (
    Schedule,
    Simulator,
    SolverFailure,
    StepReport,
    paper_to_rep,
    rep_to_paper,
)
from flycast_ros.core.solvers.tension import (
    EJ,
    K_N,
    K_T,
    MU,
    OUT_F1,
    OUT_F2,
    OUT_KAPPA,
    OUT_THETA_TT,
    OUT_V1,
    OUT_V2,
    OUT_VX,
    OUT_VZ,
    LineOperators,
    W,
    accelerations,
    band_factor,
    band_solve,
    cumulative,
)

CURVED = 4.0
"""Where the line is curved, its bending adds to the tension's transverse wave as a tension
of CURVED EJ kappa^2 would (the linearised tension equation's 2 kappa f2' term): part of
the transverse wave's bound of a substep."""
STABLE_FRACTION = 0.8
"""The substep as a fraction of the estimated stability limit (:meth:`TensionSimulator.
stable_step`)."""


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _substeps(theta, omega, theta_tt, tip, dt, substeps, bend2, string2, lu, kl, args, ws, ab,
              out, step, omega_next):  # fmt: skip  # pragma: no cover - compiled
    """``substeps`` substeps of a scheduled step of ``dt`` s, in place on theta, omega,
    theta_tt [n] (out holds the last evaluation): velocity Verlet, or with ``lu`` (the band
    factors of I - h^2/4 L, L the bending operator, h the substep, kl its half-width; empty:
    explicit) bending by the average-acceleration rule (module docstring). tip [3, 2]: the
    rod tip's velocity at the step's start, middle and end (paper frame). bend2 (1/s^2) and
    string2 (m/N/s^2) bound the squared frequencies a substep must resolve, bend2 + string2
    max(f1 / mu) (bend2 0 when bending is implicit): returns False, the state part-stepped,
    if a substep exceeded 2 rad at that bound (the tension grew too much) or a value is not
    finite. step, omega_next [n]: scratch."""
    h_sub = dt / substeps
    lin = -3.0 * tip[0] + 4.0 * tip[1] - tip[2]  # V(tau) = V0 + lin tau + quad tau^2
    quad = 2.0 * tip[0] - 4.0 * tip[1] + 2.0 * tip[2]
    n = theta.shape[0]
    v_tip, a_tip = np.empty(2), np.empty(2)
    h, sec, ej_half, fly, central, staggered, one1, one2, ghosts, kinks, free_end = args
    for k in range(substeps):
        tau = (k + 1.0) / substeps
        for d in range(2):
            v_tip[d] = tip[0, d] + lin[d] * tau + quad[d] * tau * tau
            a_tip[d] = (lin[d] + 2.0 * quad[d] * tau) / dt
        for j in range(n):
            step[j] = h_sub * (omega[j] + 0.5 * h_sub * theta_tt[j])  # h omega_n+1/2
        if lu.shape[0] > 0:  # (I - h^2/4 L) (theta_n+1 - theta_n) = h omega_n+1/2
            band_solve(lu, step, kl, kl)
        for j in range(n):
            theta[j] += step[j]
            omega[j] += 0.5 * h_sub * theta_tt[j]  # now omega_n+1/2
            # omega_n+1 for the velocity-dependent forces, from theta_n+1 - theta_n = h
            # (omega_n + omega_n+1) / 2, which both rules keep
            omega_next[j] = 2.0 * step[j] / h_sub - (omega[j] - 0.5 * h_sub * theta_tt[j])
        accelerations(theta, omega_next, v_tip, a_tip, theta_tt, h, sec, ej_half, fly, central,
                      staggered, one1, one2, ghosts, kinks, free_end, ws, ab,
                      out)  # fmt: skip
        largest = 0.0
        finite = True
        for j in range(n):
            theta_tt[j] = out[OUT_THETA_TT, j]
            omega[j] += 0.5 * h_sub * theta_tt[j]
            finite = finite and np.isfinite(theta_tt[j])
            largest = max(largest, (out[OUT_F1, j] + CURVED * sec[EJ, j] * out[OUT_KAPPA, j]
                                    ** 2) / sec[MU, j])  # fmt: skip
        if not finite or (bend2 + string2 * largest) * h_sub * h_sub > 4.0:
            return False
    return True


@dataclass(frozen=True)
class AngleDifferences:
    """The discretisation in s of :class:`TensionSimulator`, as the simulators' callers see
    it: fourth-order central differences on the angle at every point."""

    name = "angle_differences"
    points_per_interval = 1

    def n_nodes(self, n_points: int) -> int:
        """Unknowns' points among ``n_points``: all of them."""
        return n_points

    def positions(self, theta: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Offsets [n, 2] (paper frame, m) of the points from the rod tip, from the tangent
        angles theta [n] (rad) and the intervals' lengths h [n-1] (m, all equal), fourth
        order: the integral of a1(theta) by the cubic through four neighbouring points."""
        theta = np.asarray(theta, dtype=float)
        out = np.empty((theta.shape[0], 2))
        cumulative(np.stack((np.sin(theta), -np.cos(theta)), axis=-1), float(h[0]), out)
        return out


@dataclass
class _Level:
    """The state at the current time: theta, theta_t, theta_tt [n] (rad, rad/s, rad/s^2) and
    the inertial velocity [n, 2] (paper frame, m/s)."""

    theta: np.ndarray
    theta_t: np.ndarray
    theta_tt: np.ndarray
    velocity: np.ndarray


def bending_operator(operators: LineOperators) -> np.ndarray:
    """The discrete bending operator L [n, n] of a line: theta_tt = L theta for a small
    bend of the line lying straight (theta = pi), at rest, without drag, gravity or the
    fly's forces (the fly's mass kept: it enters the end conditions); exact, since bending
    is linear in theta (M = EJ theta'), by central differences of :func:`accelerations`."""
    h, rows, ej_half, fly, central, staggered, one1, one2, ghosts, kinks, free_end = (
        operators.arguments())  # fmt: skip
    rows = rows.copy()
    rows[[K_T, K_N, W]] = 0.0
    quiet = (h, rows, ej_half, (fly[0], 0.0, 0.0), central, staggered, one1, one2, ghosts,
             kinks, free_end)  # fmt: skip
    n = rows.shape[1]
    ws, ab = operators.scratch()
    out = np.empty((8, n))
    zeros, theta = np.zeros(2), np.full(n, np.pi)
    operator = np.empty((n, n))
    eps = 1e-6
    for i in range(n):
        column = []
        for sign in (1.0, -1.0):
            shifted = theta.copy()
            shifted[i] += sign * eps
            accelerations(shifted, np.zeros(n), zeros, zeros, np.zeros(n), *quiet, ws, ab, out)
            column.append(out[OUT_THETA_TT].copy())
        operator[:, i] = (column[0] - column[1]) / (2.0 * eps)
    return operator


@functools.cache
def bending_radius() -> float:
    """The largest |eigenvalue| of :func:`bending_operator`, times h^4 mu / EJ, on a
    uniform line without a fly (the ratio depends on neither h nor the line)."""
    material = LineMaterial()
    grid = make_grid((Section(1.0, 1e-3, 1e-3),), 1.0, 1.0 / 40, material)
    model = LineModel(grid, material, Environment(drag=False, gravity=False), NO_FLY)
    operator = bending_operator(LineOperators.of(model))
    scale = grid.ds**4 * grid.mass_per_length[0] / grid.bending_stiffness[0]
    return float(np.max(np.abs(np.linalg.eigvals(operator))) * scale)


def _band(matrix: np.ndarray, tiny: float = 1e-12) -> tuple[np.ndarray, int]:
    """The band of ``matrix`` [n, n] (entries below tiny times its largest dropped: the
    central differences' round-off) as band storage [n, 2 k + 1] and its half-width k."""
    n = matrix.shape[0]
    rows, cols = np.nonzero(np.abs(matrix) > tiny * np.max(np.abs(matrix)))
    k = int(np.max(np.abs(rows - cols)))
    band = np.zeros((n, 2 * k + 1))
    for i in range(n):
        for j in range(max(0, i - k), min(n, i + k + 1)):
            band[i, k + j - i] = matrix[i, j]
    return band, k


class TensionSimulator:
    """Steps the line's angle form from an initial shape at rest, driven by a rod-tip motion:
    the interface of :class:`~flycast_ros.core.simulation.Simulator` (``step``,
    ``step_within``, ``advance_to``, ``snapshot``, ``reset``, ``next_dt``, ``time``, ``y``,
    ``history``).

    ``implicit_bending``: bending by the average-acceleration rule (substeps as long as the
    transverse wave allows) instead of explicitly (substeps as short as bending needs)."""

    name = "tension"
    discretisation = AngleDifferences()
    graded_grids = False

    def __init__(self, model: LineModel, schedule: Schedule, initial_theta: np.ndarray,
                 max_retries: int = 6, sections: tuple[Section, ...] = (),
                 implicit_bending: bool = False,
                 fixed_substep: float | None = None) -> None:  # fmt: skip
        """``initial_theta`` [n]: paper tangent angles of the line at rest at t = 0;
        ``sections``: the line's taper (:meth:`LineOperators.of`); ``fixed_substep`` (s):
        substeps of this length at most, whatever the stability estimate, and no check of
        it (for measuring the stability limit)."""
        self.model, self.schedule, self.max_retries = model, schedule, max_retries
        self.solver = self  # what callers ask of a simulator's solver: name, discretisation
        self.operators = LineOperators.of(model, sections)
        self._args = self.operators.arguments()
        self._scratch = self.operators.scratch()
        n = model.n_nodes
        self._out = np.zeros((8, n))
        self._step_scratch, self._omega_next = np.empty(n), np.empty(n)
        grid = model.grid
        mu, ej = grid.mass_per_length, grid.bending_stiffness
        h = grid.ds
        # squared frequencies bounding the discrete line's (module docstring)
        self._bend2 = bending_radius() * float(np.max(ej / mu)) / h**4
        self._string2 = 16.0 / 3.0 / h**2  # times max(f1 / mu); 16/3: the 4th-order D2's
        self.implicit_bending = implicit_bending
        self._half_width = 0
        if implicit_bending:
            self._bending, self._half_width = _band(bending_operator(self.operators))
            self._bend2 = 0.0
        self._factors: dict[float, np.ndarray] = {}
        self.fixed_substep = fixed_substep
        if fixed_substep is not None:
            self._bend2, self._string2 = 0.0, 0.0  # no check: only non-finite values fail
        self._initial_theta = np.asarray(initial_theta, dtype=float).copy()
        self.reset()

    def _implicit_factors(self, h_sub: float) -> np.ndarray:
        """The band factors of I - h^2/4 L for substeps of h_sub s (empty: explicit)."""
        if not self.implicit_bending:
            return np.empty((0, 1))
        lu = self._factors.get(h_sub)
        if lu is None:
            if len(self._factors) > 16:
                self._factors.clear()
            lu = -0.25 * h_sub**2 * self._bending
            lu[:, self._half_width] += 1.0
            band_factor(lu, self._half_width, self._half_width)
            self._factors[h_sub] = lu
        return lu

    def stable_step(self) -> float:
        """The longest substep (s) the scheme is stable on at the line's present tension,
        estimated from the discrete line's fastest mode: 2 / sqrt(bending + string), the
        bending part the largest eigenvalue of the discrete operator times EJ / mu / h^4, the
        string part 16/3 T / mu / h^2 (T the largest tension)."""
        grid = self.model.grid
        largest = float(np.max((self._out[OUT_F1] + CURVED * grid.bending_stiffness
                                * self._out[OUT_KAPPA] ** 2) / grid.mass_per_length))  # fmt: skip
        bound = self._bend2 + self._string2 * max(largest, 0.0)
        return 2.0 / math.sqrt(bound) if bound > 0.0 else math.inf

    def reset(self) -> None:
        """Lay the line out again at rest, time 0, rod tip at the origin."""
        n = self._initial_theta.shape[0]
        self.time = 0.0
        self._theta = self._initial_theta.copy()
        self._omega = np.zeros(n)
        self._theta_tt = np.zeros(n)
        self._out[:] = 0.0
        self._started = False
        self.tip_position = np.zeros(2)  # paper frame
        self._tip_velocity = np.zeros(2)  # paper frame, at self.time
        self.last_dt, self.last_iterations = 0.0, 0
        self._step_cap = math.inf
        self.schedule.reset()
        self._evaluate(np.zeros(2), np.zeros(2))

    def _evaluate(self, v_tip: np.ndarray, a_tip: np.ndarray) -> None:
        accelerations(self._theta, self._omega, v_tip, a_tip, self._theta_tt, *self._args,
                      *self._scratch, self._out)  # fmt: skip
        self._theta_tt[:] = self._out[OUT_THETA_TT]

    @property
    def y(self) -> np.ndarray:
        """[n, 6]: v1, v2, theta, kappa, f1, f2 at every point (eq. 45's unknowns)."""
        out = self._out
        y = np.empty((out.shape[1], 6))
        y[:, V1], y[:, V2], y[:, THETA] = out[OUT_V1], out[OUT_V2], self._theta
        y[:, KAPPA], y[:, F1], y[:, F2] = out[OUT_KAPPA], out[OUT_F1], out[OUT_F2]
        return y

    @property
    def history(self) -> _Level:
        """The current level: theta, its rates and the inertial velocity [n, 2]."""
        velocity = np.stack((self._out[OUT_VX], self._out[OUT_VZ]), axis=-1)
        return _Level(self._theta.copy(), self._omega.copy(), self._theta_tt.copy(), velocity)

    def step(self, rod_tip: RodTipMotion, t_max: float | None = None) -> StepReport:
        """Take one scheduled step, not past ``t_max`` (s), landing on it as
        :meth:`Simulator.step` does, in substeps; retried in more of them if the tension
        outgrew the substep. ``iterations`` of the report: substeps (one tension solve
        each)."""
        if t_max is not None and self.reached(t_max):
            raise ValueError(f"no time left to step: t={self.time}, t_max={t_max}")
        return self._step(rod_tip, self.schedule.propose(self.time, rod_tip), t_max)

    def _step(self, rod_tip: RodTipMotion, proposed: float, t_max: float | None) -> StepReport:
        """:meth:`step` from the schedule's ``proposed`` size (s) at the current time."""
        dt, end = self._fit(min(proposed, self._step_cap), t_max)
        tip = np.empty((3, 2))
        tip[0] = self._tip_velocity
        tip[1] = rep_to_paper(np.asarray(rod_tip.velocity(self.time + 0.5 * dt), dtype=float))
        tip[2] = rep_to_paper(np.asarray(rod_tip.velocity(self.time + dt), dtype=float))
        if not self._started:  # the acceleration at rest, with the stroke's first
            self._evaluate(tip[0], (-3.0 * tip[0] + 4.0 * tip[1] - tip[2]) / dt)
            self._started = True
        saved = (self._theta.copy(), self._omega.copy(), self._theta_tt.copy(),
                 self._out.copy())  # fmt: skip
        longest = self.fixed_substep or STABLE_FRACTION * self.stable_step()
        substeps = max(1, math.ceil(dt / longest - 1e-9))
        retries = 0
        while not _substeps(self._theta, self._omega, self._theta_tt, tip, dt, substeps,
                            self._bend2, self._string2, self._implicit_factors(dt / substeps),
                            self._half_width, self._args, *self._scratch, self._out,
                            self._step_scratch, self._omega_next):  # fmt: skip
            self._theta[:], self._omega[:], self._theta_tt[:], self._out[:] = saved
            if retries == self.max_retries:
                raise SolverFailure(f"step at t={self.time:.6f} s not stable in {substeps} "
                                    "substeps")  # fmt: skip
            retries, substeps = retries + 1, 2 * substeps
        self.schedule.accept(StepOutcome(dt, substeps, 0.0, 0.0))
        self.tip_position = self.tip_position + dt * (tip[0] + 4.0 * tip[1] + tip[2]) / 6.0
        self._tip_velocity = tip[2]
        self.time = end
        self.last_dt, self.last_iterations = dt, substeps
        return StepReport(self.time, dt, substeps, retries, 0.0, 0.0, 0)

    # The Simulator's own: they read only step(), _step(), schedule, _step_cap, time, y,
    # positions(), end_velocities(), model, last_dt and last_iterations, which this class
    # has in the same sense.
    reached = Simulator.reached
    _fit = Simulator._fit
    advance_to = Simulator.advance_to
    next_dt = Simulator.next_dt
    step_within = Simulator.step_within
    snapshot = Simulator.snapshot

    def positions(self) -> np.ndarray:
        """Point positions [n, 2] in the paper frame."""
        grid = self.model.grid
        return self.tip_position + self.discretisation.positions(self._theta, grid.intervals)

    def end_velocities(self) -> np.ndarray:
        """Inertial velocities [2, 2] of the rod-tip end and of the fly end, REP-103 (x, z), m/s."""
        return paper_to_rep(np.array([[self._out[OUT_VX, i], self._out[OUT_VZ, i]]
                                      for i in (0, -1)]))  # fmt: skip
