"""Time stepping of the fly line: one two-point problem per step, on a schedule, with retries.

Input is the rod tip's velocity in REP-103 (x forward, z up); output is the line state in
REP-103 too. The paper frame (e1 down, e2 horizontal) is used only inside: the conversion
happens here, at the edge of the core.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numba
import numpy as np

from flycast_ros.core.model import F1, F2, KAPPA, THETA, V1, V2, LineModel, inertial_velocity
from flycast_ros.core.rod_tip import RodTipMotion
from flycast_ros.core.schedule import StepOutcome
from flycast_ros.core.solvers.collocation import Discretisation
from flycast_ros.core.solvers.common import SolveResult
from flycast_ros.core.time_scheme import (
    GeneralizedTrapezoid,
    History,
    TimeDerivatives,
    TimeScheme,
)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _all_finite(y):  # pragma: no cover - compiled
    """Whether every entry of y [nn, 6] is finite (compiled: no temporaries)."""
    for j in range(y.shape[0]):
        for p in range(y.shape[1]):
            if not np.isfinite(y[j, p]):
                return False
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _velocity_and_differences(y, theta_pred, vel_pred, vel):  # pragma: no cover - compiled
    """The inertial velocity vel [nn, 2] of the solution y [nn, 6] (:func:`inertial_velocity`),
    and its largest differences from the predictor: in theta (rad) and in velocity (m/s)."""
    inertial_velocity(y, vel)
    theta_err, vel_err2 = 0.0, 0.0
    for j in range(y.shape[0]):
        theta_err = max(theta_err, abs(y[j, THETA] - theta_pred[j]))
        d1, d2 = vel[j, 0] - vel_pred[j, 0], vel[j, 1] - vel_pred[j, 1]
        vel_err2 = max(vel_err2, d1 * d1 + d2 * d2)
    return theta_err, np.sqrt(vel_err2)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _extrapolate(y, rate, curvature, h, last_dt):  # pragma: no cover - compiled
    """y [nn, 6] extrapolated by h (s) from its divided differences over the last three
    levels (``rate``, ``curvature`` [nn, 6]; ``last_dt`` the last step, s): the quadratic
    through them, in a new array (compiled: one pass, no temporaries)."""
    out = np.empty_like(y)
    for j in range(y.shape[0]):
        for p in range(y.shape[1]):
            out[j, p] = y[j, p] + h * (rate[j, p] + (h + last_dt) * curvature[j, p])
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _next_level(y, y_solved, fraction, dt, rate, last_dt):  # pragma: no cover - compiled
    """The step's end y [nn, 6] from the solution at ``fraction`` of a step of ``dt`` s (the
    straight line through y and it), and the new divided differences (rate, curvature) of
    :func:`_extrapolate`, in new arrays (compiled: one pass, no temporaries, and reciprocals
    taken once instead of a division per entry)."""
    y_next, rate_next, curvature_next = np.empty_like(y), np.empty_like(y), np.empty_like(y)
    inv_fraction, inv_dt, inv_span = 1.0 / fraction, 1.0 / dt, 1.0 / (dt + last_dt)
    for j in range(y.shape[0]):
        for p in range(y.shape[1]):
            z = y_solved[j, p]
            if fraction != 1.0:
                z = y[j, p] + (z - y[j, p]) * inv_fraction
            r = (z - y[j, p]) * inv_dt
            y_next[j, p], rate_next[j, p] = z, r
            curvature_next[j, p] = (r - rate[j, p]) * inv_span
    return y_next, rate_next, curvature_next


def _cubic_weights(s_old: np.ndarray, s_new: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lagrange interpolation from the points s_old [n] to s_new [m] (each increasing, in
    metres): for each new point the indices [m, k] of the k = min(4, n) consecutive old
    points about it (two on either side, shifted inwards at the ends) and their weights
    [m, k]. At an old point the weights are exactly 1 and 0."""
    n = s_old.shape[0]
    k = min(4, n)
    left = np.searchsorted(s_old, s_new, side="right") - 1
    index = np.clip(left - (k - 1) // 2, 0, n - k)[:, None] + np.arange(k)
    x = s_old[index]  # [m, k]
    weights = np.ones_like(x)
    for i in range(k):
        for q in range(k):
            if q != i:
                weights[:, i] *= (s_new - x[:, q]) / (x[:, i] - x[:, q])
    return index, weights


LANDING_FRACTION = 1e-3
"""A step that would end short of its ``t_max`` (an output time, say) by at most this
fraction of itself ends on ``t_max`` instead, stretched by at most as much, and the clock is
set to ``t_max`` exactly. Otherwise the remainder, the rounding error that simulated time
gathers (some 1e-14 s after tens of seconds of fixed steps), would be a step of its own,
and no solve survives a step below about 1e-10 s (its time rates go as 1/dt and 1/dt^2).
The fraction must exceed that rounding (n steps to a frame times the spacing of doubles at
t: below 1e-5 of a step up to t = 1e5 s) and leave the shortest step, a thousandth of the
schedule's, well above 1e-10 s (2e-7 s at the paper's finest 0.2 ms; steps down to 1e-8 s
were solved on the benchmark cast, 1e-10 s not always); a step longer by 0.1 % changes its
local error, O(dt^2) to O(dt^3), by 0.3 % at most."""


def inextensible_velocity(
    offsets: np.ndarray, velocity: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The part of a velocity field that the inextensible line can move with, and its angular
    rates: paper frame throughout.

    ``offsets`` [nn, 2] (m): the points of the line; ``velocity`` [nn, 2] (m/s): a velocity at
    each. Every chord between neighbouring points keeps its length, so of the chord's rate of
    change it keeps the part across it, its turn at the rate omega_j = dV_j . a2_j / |c_j|
    (a1_j the chord's direction, a2_j its normal as in eq. 1), and drops the part along it.
    Returns the field that moves the first point as given and turns every chord so, [nn, 2],
    and theta_t [nn] (rad/s): each point the mean of its chords' omega (the end points their
    one chord's). A field of a moving inextensible line (a rigid motion, say) comes back as
    it was, to round-off.
    """
    chord = np.diff(offsets, axis=0)
    length = np.hypot(chord[:, 0], chord[:, 1])
    a1 = chord / length[:, None]
    a2 = np.stack((-a1[:, 1], a1[:, 0]), -1)  # a1 = (sin, -cos), a2 = (cos, sin)
    turn = np.einsum("ij,ij->i", np.diff(velocity, axis=0), a2)  # omega_j |c_j|, m/s
    kept = velocity[0] + np.vstack((np.zeros((1, 2)), np.cumsum(turn[:, None] * a2, axis=0)))
    omega = turn / length
    theta_t = np.empty(offsets.shape[0])
    theta_t[1:-1] = 0.5 * (omega[1:] + omega[:-1])
    theta_t[0], theta_t[-1] = omega[0], omega[-1]
    return kept, theta_t


class SolverFailure(RuntimeError):
    """A step could not be solved even after the allowed retries with smaller steps: from
    ``time`` (s), tried last with ``dt`` (s), the last solve's ``reason`` (the solver's:
    "budget", "singular", "non-finite", ...). The simulator's state is the last step's."""

    def __init__(self, message: str, time: float = math.nan, dt: float = math.nan,
                 reason: str = "") -> None:  # fmt: skip
        super().__init__(message)
        self.time, self.dt, self.reason = time, dt, reason


class BoundaryValueSolver(Protocol):
    """The interface the boundary-value solvers implement: ``discretisation`` says how the
    points of the model's grid are discretised in s (and integrated to positions);
    ``graded_grids`` whether the solver takes grids of unequal spacing."""

    name: str
    discretisation: Discretisation
    graded_grids: bool

    def solve(
        self, model: LineModel, td: TimeDerivatives, tip_velocity: np.ndarray, y_guess: np.ndarray
    ) -> SolveResult: ...


class Schedule(Protocol):
    """The interface of the time-step schedules."""

    def propose(self, t: float, rod_tip: RodTipMotion) -> float: ...

    def accept(self, outcome: StepOutcome) -> bool: ...

    def reset(self) -> None: ...


def rep_to_paper(vec: np.ndarray) -> np.ndarray:
    """REP-103 (x forward, z up) components [..., 2] to the paper's (e1 down, e2 backward)."""
    return np.negative(np.asarray(vec, dtype=float)[..., ::-1])


def paper_to_rep(vec: np.ndarray) -> np.ndarray:
    """The paper's (e1, e2) components [..., 2] to REP-103 (x, z); the map is its own inverse."""
    return rep_to_paper(vec)


def theta_from_direction(direction: np.ndarray) -> np.ndarray:
    """Paper tangent angle theta (rad) of REP-103 unit tangents (tx, tz) [..., 2]."""
    return np.arctan2(-direction[..., 1], direction[..., 0])


@dataclass(frozen=True)
class StepReport:
    """One accepted step: end time t (s), its size dt (s), Newton iterations of the accepted
    solve, retries (failed or rejected attempts before it), the predictor differences, and
    the Jacobians factorised in the accepted solve."""

    t: float
    dt: float
    iterations: int
    retries: int
    theta_error: float
    velocity_error: float
    factorizations: int = 0


@dataclass(frozen=True)
class _Attempt:
    """One solve of a step, at the scheme's level inside it: its result, rod-tip velocity [2]
    and time rates there, and if it converged the inertial velocity [nn, 2] there and the
    predictor differences (rad, m/s)."""

    result: SolveResult
    tip_velocity: np.ndarray
    scheme: TimeScheme
    td: TimeDerivatives
    velocity: np.ndarray | None
    theta_error: float
    velocity_error: float


@dataclass(frozen=True)
class LineSnapshot:
    """The line at one time, REP-103 (x forward, z up, origin at the rod tip's start), SI units.

    s, x, z, tension, shear, curvature: [nn]. Curvature is d(phi)/ds with phi the tangent's
    angle from +x toward +z; shear is the internal force along the normal obtained by
    turning the tangent by +90 degrees from +x toward +z. Tension > 0, compression < 0.
    tip_velocity, fly_velocity, rod_tip_force: [2] (x, z); rod_tip_force is the line's pull
    on the rod tip (N).
    """

    t: float
    s: np.ndarray
    x: np.ndarray
    z: np.ndarray
    tension: np.ndarray
    shear: np.ndarray
    curvature: np.ndarray
    tip_velocity: np.ndarray
    fly_velocity: np.ndarray
    rod_tip_force: np.ndarray
    dt: float
    iterations: int


class Simulator:
    """Steps the line from an initial shape at rest, driven by a rod-tip motion."""

    def __init__(
        self,
        model: LineModel,
        solver: BoundaryValueSolver,
        scheme: TimeScheme,
        schedule: Schedule,
        initial_theta: np.ndarray,
        max_retries: int = 6,
        initial_velocity: np.ndarray | None = None,
    ) -> None:
        """``initial_theta`` [nn]: paper tangent angles of the line at t = 0.
        ``initial_velocity`` [nn, 2]: the points' velocities at t = 0 (REP-103 x, z, m/s;
        the first is the rod tip's), of which the line takes the part it can move with
        (:func:`inextensible_velocity`); None: at rest."""
        self.model, self.solver, self.scheme, self.schedule = model, solver, scheme, schedule
        self.max_retries = max_retries
        self._initial_theta = np.asarray(initial_theta, dtype=float).copy()
        self._initial_velocity = (
            None if initial_velocity is None else np.array(initial_velocity, dtype=float)
        )
        self.reset()

    def reset(self) -> None:
        """Lay the line out again in its initial state (at rest unless given a velocity), time
        0, rod tip at the origin."""
        theta = self._initial_theta
        self.time = 0.0
        self.y = np.zeros((theta.shape[0], 6))
        self.y[:, THETA] = theta
        self.y[:, KAPPA] = np.gradient(theta, self.model.grid.s)
        self.y[[0, -1], KAPPA] = 0.0
        if self._initial_velocity is None:
            self.history = History.at_rest(theta)
            self._tip_velocity = np.zeros(2)  # paper frame, at self.time
        else:
            offsets = self.solver.discretisation.positions(theta, self.model.grid.intervals)
            velocity, theta_t = inextensible_velocity(offsets,
                                                      rep_to_paper(self._initial_velocity))
            self.history = History.initial(theta, theta_t, velocity)
            sin, cos = np.sin(theta), np.cos(theta)
            self.y[:, V1] = sin * velocity[:, 0] - cos * velocity[:, 1]  # L(theta) V, eq. (1)
            self.y[:, V2] = cos * velocity[:, 0] + sin * velocity[:, 1]
            self._tip_velocity = velocity[0].copy()
        # Divided differences of y over the last three levels (zero at rest), for the guess.
        self._y_rate = np.zeros_like(self.y)  # (y_n - y_n-1) / dt_n
        self._y_curvature = np.zeros_like(self.y)  # (rate_n - rate_n-1) / (dt_n + dt_n-1)
        self.tip_position = np.zeros(2)  # paper frame
        self.last_dt, self.last_iterations = 0.0, 0
        self._step_cap = math.inf  # s: after a failed step, its halved size, doubling back
        self.schedule.reset()

    def _step_scheme(self) -> TimeScheme:
        """The scheme of the next step: backward Euler (gamma = 1) for the first step.

        The initial history holds zero accelerations, which is not the line's true initial
        acceleration (under gravity, or moving); gamma = 1 does not use the history's
        accelerations (beta = 0), only its angles, angular rates and velocities, so the first
        step starts the scheme with rates accurate to O(dt) and the trapezoidal rule
        (gamma = 0.5) keeps its second order.
        """
        return GeneralizedTrapezoid(1.0) if self.time == 0.0 else self.scheme

    def next_dt(self, rod_tip: RodTipMotion) -> float:
        """Size (s) of the step the simulator would take next, before any retry."""
        return min(float(self.schedule.propose(self.time, rod_tip)), self._step_cap)

    def step(self, rod_tip: RodTipMotion, t_max: float | None = None) -> StepReport:
        """Take one step on the schedule, not past ``t_max`` (s); retried smaller on failure.

        A step that would end within :data:`LANDING_FRACTION` of itself short of ``t_max``,
        or past it, ends on ``t_max`` exactly: a driver that passes its output times as
        ``t_max`` lands on each without a sliver of a step before it. ValueError if the
        clock has :meth:`reached` ``t_max`` already.

        After a step whose solve failed and was halved, the next steps start from the
        halved size (of the step as proposed, before any cut to ``t_max``) and double back to
        the schedule's, so a violent stretch (a fast stop) does not fail the first tries of
        every step in it again (a step the schedule rejects is the schedule's to resize).
        """
        if t_max is not None and self.reached(t_max):
            raise ValueError(f"no time left to step: t={self.time}, t_max={t_max}")
        return self._step(rod_tip, self.schedule.propose(self.time, rod_tip), t_max)

    def step_within(self, rod_tip: RodTipMotion, t_end: float) -> StepReport | None:
        """Take the next scheduled step whole if it ends by ``t_end`` (s, to 1e-9 s), as
        :meth:`step` with no ``t_max``; else None, and nothing is done. A live driver takes
        only whole steps: it waits until its input covers the next one, and asks the
        schedule once a step rather than once in :meth:`next_dt` and again in :meth:`step`."""
        proposed = self.schedule.propose(self.time, rod_tip)
        if self.time + min(float(proposed), self._step_cap) > t_end + 1e-9:
            return None
        return self._step(rod_tip, proposed, None)

    def _step(self, rod_tip: RodTipMotion, proposed: float, t_max: float | None) -> StepReport:
        """:meth:`step` from the schedule's ``proposed`` size (s) at the current time."""
        start = min(proposed, self._step_cap)
        dt, end = self._fit(start, t_max)
        halvings = 0
        for retries in range(self.max_retries + 1):
            attempt = self._attempt(rod_tip, dt)
            result = attempt.result
            if attempt.velocity is not None:
                turn = np.abs(result.y[:, THETA] - self.y[:, THETA]).max()
                outcome = StepOutcome(dt, result.iterations, attempt.theta_error,
                                      attempt.velocity_error,
                                      float(turn) / (attempt.scheme.fraction * dt))  # fmt: skip
                if self.schedule.accept(outcome):
                    self._commit(attempt, dt, end)
                    if halvings:
                        self._step_cap = start / 2**halvings
                    elif self._step_cap < math.inf:
                        doubled = 2.0 * self._step_cap
                        self._step_cap = doubled if doubled < proposed else math.inf
                    return StepReport(
                        self.time, dt, result.iterations, retries, attempt.theta_error,
                        attempt.velocity_error, result.factorizations,
                    )  # fmt: skip
                dt, end = self._fit(min(dt, self.schedule.propose(self.time, rod_tip)), t_max)
            else:
                dt, halvings = 0.5 * dt, halvings + 1
                end = self.time + dt
        reason = result.notes.get("reason", "not converged")
        raise SolverFailure(
            f"step at t={self.time:.6f} s not solved after {self.max_retries} retries "
            f"(last dt={dt:.3g} s, {reason})",
            self.time, dt, reason,
        )  # fmt: skip

    def _fit(self, dt: float, t_max: float | None) -> tuple[float, float]:
        """(size, end time) of a step of about ``dt`` s from now, not past ``t_max``: the step
        to ``t_max`` exactly if it would end past it or short of it by at most
        :data:`LANDING_FRACTION` of ``dt``."""
        if t_max is not None and t_max - self.time <= (1.0 + LANDING_FRACTION) * dt:
            return t_max - self.time, t_max
        return dt, self.time + dt

    def reached(self, t: float) -> bool:
        """Whether the clock has reached ``t`` (s): it is past ``t``, on it, or short of it by at
        most :data:`LANDING_FRACTION` of the last step (a clock stepped without ``t_max``
        may stop that short of a time; no step is taken for the rest)."""
        return t - self.time <= LANDING_FRACTION * self.last_dt

    def advance_to(self, t_end: float, rod_tip: RodTipMotion) -> list[StepReport]:
        """Step until ``t_end`` (s) exactly (until the clock has :meth:`reached` it)."""
        reports = []
        while not self.reached(t_end):
            reports.append(self.step(rod_tip, t_end))
        return reports

    def step_inputs(self, rod_tip: RodTipMotion, dt: float):
        """What a step of ``dt`` s from the current state hands the solver, and its predictor,
        all at the level where the scheme solves (its ``fraction`` of the step: the end for
        all but generalised-alpha): (time rates, rod-tip velocity [2] in the paper frame,
        Newton's first guess [nn, 6], predicted theta [nn], predicted inertial velocity [nn, 2])."""
        scheme = self._step_scheme()
        td = scheme.derivatives(self.history, dt)
        f = scheme.fraction
        h = f * dt
        # The rod tip's velocity at the solved level: the same blend of its velocities at the
        # step's ends as the level is of the line's, so the extrapolated step end of the line
        # moves with the rod tip exactly.
        v_tip = rep_to_paper(np.asarray(rod_tip.velocity(self.time + dt), dtype=float))
        if f != 1.0:
            v_tip = self._tip_velocity + f * (v_tip - self._tip_velocity)
        # The predictor of the solved level: the scheme's blend of now and the predicted step
        # end (the Taylor value at t + h would make the schedule's error estimate measure the
        # angular acceleration).
        theta_pred, vel_pred = self.history.predict(dt, f)
        # Newton's first guess: y extrapolated quadratically in time from the last three
        # levels (an O(dt^3) guess saves iterations where the Taylor predictor's O(dt^2)
        # velocity error or a stale kappa or force would cost one), theta from the scheme's
        # Taylor predictor. The predictor alone is the error estimate of the schedule.
        guess = _extrapolate(self.y, self._y_rate, self._y_curvature, h, self.last_dt)
        guess[:, THETA] = theta_pred
        return td, v_tip, guess, theta_pred, vel_pred

    def _attempt(self, rod_tip: RodTipMotion, dt: float) -> _Attempt:
        td, v_tip, guess, theta_pred, vel_pred = self.step_inputs(rod_tip, dt)
        scheme = self._step_scheme()
        result = self.solver.solve(self.model, td, v_tip, guess)
        if not (result.converged and _all_finite(result.y)):
            result.converged = False
            return _Attempt(result, v_tip, scheme, td, None, np.inf, np.inf)
        vel = np.empty((result.y.shape[0], 2))
        theta_err, vel_err = _velocity_and_differences(result.y, theta_pred, vel_pred, vel)
        return _Attempt(result, v_tip, scheme, td, vel, theta_err, vel_err)

    def _commit(self, attempt: _Attempt, dt: float, end: float) -> None:
        """Make the attempt's solution of a step of ``dt`` s the current level, at time ``end``."""
        scheme, y = attempt.scheme, attempt.result.y
        self.history = scheme.level_after(self.history, dt, attempt.td, y[:, THETA],
                                          attempt.velocity)  # fmt: skip
        v_tip, f = attempt.tip_velocity, scheme.fraction
        if f != 1.0:  # solved inside the step: extrapolate to its end, as the line
            v_tip = self._tip_velocity + (v_tip - self._tip_velocity) / f
        self.tip_position = self.tip_position + 0.5 * dt * (self._tip_velocity + v_tip)
        self._tip_velocity = v_tip
        self.y, self._y_rate, self._y_curvature = _next_level(
            self.y, y, f, dt, self._y_rate, self.last_dt
        )
        self.time = end
        self.last_dt, self.last_iterations = dt, attempt.result.iterations

    def regrid(self, model: LineModel) -> None:
        """Carry the line onto ``model``, the same line's model on other points in s (a mesh
        graded to follow the loop, say): every per-point quantity of the state, the history
        and the initial shape interpolated in s by the cubic through four consecutive old
        points about each new one (:func:`_cubic_weights`; fourth order where the state is
        smooth). Points both grids share keep their values exactly; the next solve
        factorises afresh. ValueError, with the state untouched, for another line or a grid
        the solver cannot take."""
        old = self.model
        s_old, s_new = old.grid.s, model.grid.s
        parts = ("material", "environment", "fly")
        same_line = all(getattr(model, part) == getattr(old, part) for part in parts)
        if not same_line or abs(s_new[-1] - s_old[-1]) > 1e-12 * s_old[-1]:
            raise ValueError("regrid carries a line onto other points of the same line only")
        self.solver.discretisation.check(model)
        if not (model.grid.uniform or self.solver.graded_grids):
            raise ValueError(f"the {self.solver.name} solver needs a uniform grid")
        index, weights = _cubic_weights(s_old, s_new)

        def move(values: np.ndarray) -> np.ndarray:
            return np.einsum("nk,nk...->n...", weights, values[index])

        self.history = self.history.mapped(move)
        self.y, self._y_rate, self._y_curvature = map(move, (self.y, self._y_rate,
                                                             self._y_curvature))  # fmt: skip
        self._initial_theta = move(self._initial_theta)
        if self._initial_velocity is not None:
            self._initial_velocity = move(self._initial_velocity)
        self.model = model

    def positions(self) -> np.ndarray:
        """Point positions [nn, 2] in the paper frame, integrated from theta as the solver's
        discretisation in s does."""
        grid = self.model.grid
        offsets = self.solver.discretisation.positions(self.y[:, THETA], grid.intervals)
        return self.tip_position + offsets

    def end_velocities(self) -> np.ndarray:
        """Inertial velocities [2, 2] of the rod-tip end and of the fly end, REP-103 (x, z), m/s."""
        return paper_to_rep(self.history.velocity[[0, -1]])  # the current level's

    def snapshot(self) -> LineSnapshot:
        """The current line state in REP-103."""
        y = self.y
        theta = y[:, THETA]
        pos = paper_to_rep(self.positions())
        vel = self.end_velocities()
        a1 = np.array([np.sin(theta[0]), -np.cos(theta[0])])
        a2 = np.array([np.cos(theta[0]), np.sin(theta[0])])
        force = paper_to_rep(y[0, F1] * a1 + y[0, F2] * a2)
        return LineSnapshot(
            t=self.time,
            s=self.model.grid.s,
            x=pos[:, 0],
            z=pos[:, 1],
            tension=y[:, F1].copy(),
            shear=-y[:, F2],
            curvature=-y[:, KAPPA],
            tip_velocity=vel[0],
            fly_velocity=vel[1],
            rod_tip_force=force,
            dt=self.last_dt,
            iterations=self.last_iterations,
        )
