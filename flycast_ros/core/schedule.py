"""Time-step schedules: fixed, the paper's coarse/fine transition (67), an adaptive one, and
the live one, which goes coarse while the rod tip and the line are quiet."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flycast_ros.core.rod_tip import RodTipMotion


@dataclass(frozen=True)
class StepOutcome:
    """What a schedule learns from a solved step: its size (s), Newton iterations, the
    largest differences between the converged state and the Taylor predictor, in theta (rad)
    and in inertial velocity (m/s), and the line's largest turn rate over the step, the
    change of theta at any point over its time (rad/s)."""

    dt: float
    iterations: int
    theta_error: float
    velocity_error: float
    turn_rate: float = 0.0


@dataclass
class FixedSchedule:
    """The same step all through."""

    dt: float

    def propose(self, t: float, rod_tip: RodTipMotion) -> float:
        """Step size (s) for a step starting at ``t``."""
        return self.dt

    def accept(self, outcome: StepOutcome) -> bool:
        """Fixed steps are always accepted."""
        return True

    def reset(self) -> None:
        """Nothing to forget."""


@dataclass
class PaperSchedule:
    """Eq. (67) as read: dt = dt_c - (dt_c - dt_f) [sin(a (t - tau)) / (a (t - tau))]^2 before
    ``tau``, and dt_f from ``tau`` on ("the fine time step is used to resolve this phase of the
    cast as well as the propagation of the loop thereafter"). ``a`` (1/s) and ``tau`` (s) are not
    given in the paper."""

    dt_coarse: float
    dt_fine: float
    a: float = 20.0
    tau: float = 0.45

    def propose(self, t: float, rod_tip: RodTipMotion) -> float:
        """Step size (s) for a step starting at ``t``."""
        if t >= self.tau:
            return self.dt_fine
        x = self.a * (t - self.tau)
        return self.dt_coarse - (self.dt_coarse - self.dt_fine) * float(np.sinc(x / np.pi)) ** 2

    def accept(self, outcome: StepOutcome) -> bool:
        """Scheduled steps are always accepted."""
        return True

    def reset(self) -> None:
        """Nothing to forget."""


@dataclass
class AdaptiveSchedule:
    """A step controller that needs no prior knowledge of the stop.

    Two limits, the smaller wins, both clipped to [dt_fine, dt_coarse]:

    - rod-tip limit: the rod tip's velocity may change by at most ``max_tip_dv`` (m/s) across
      a step, checked against the rod-tip motion before the step (goes fine on the stop);
    - error limit: after each step the converged state is compared with the Taylor predictor
      (theta to second order, inertial velocity to first order); the error measure is
      max(|dtheta| / theta_tolerance, |dv| / velocity_tolerance). The next step is scaled by
      0.9 / sqrt(error) (first-order scheme for gamma != 0.5), growing at most by ``growth``;
      a step with error above ``reject_above`` is rejected and redone smaller. When the line
      is quiet the error is small and the step grows back to coarse.
    """

    # also the scenario's schedule.dt_coarse and dt_fine, for every schedule type
    # (config/scenario.py reads them)
    dt_coarse: float = 0.0075
    dt_fine: float = 0.0002
    theta_tolerance: float = 0.02  # rad
    velocity_tolerance: float = 0.5  # m/s
    max_tip_dv: float = 1.0  # m/s
    growth: float = 1.5
    reject_above: float = 4.0
    _next: float = field(default=0.0, init=False)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Start again from the fine step (the first step's predictor knows nothing)."""
        self._next = self.dt_fine

    def propose(self, t: float, rod_tip: RodTipMotion) -> float:
        """Step size (s) for a step starting at ``t``."""
        dt = float(np.clip(self._next, self.dt_fine, self.dt_coarse))
        v0 = rod_tip.velocity(t)
        for _ in range(4):
            dv = float(np.linalg.norm(rod_tip.velocity(t + dt) - v0))
            if dv <= self.max_tip_dv or dt <= self.dt_fine:
                break
            dt = max(self.dt_fine, 0.8 * dt * self.max_tip_dv / dv)
        return dt

    def accept(self, outcome: StepOutcome) -> bool:
        """Record the step; False asks the simulator to redo it with the new, smaller step."""
        err = max(
            outcome.theta_error / self.theta_tolerance,
            outcome.velocity_error / self.velocity_tolerance,
            1e-12,
        )
        factor = min(self.growth, 0.9 / np.sqrt(err))
        if err > self.reject_above and outcome.dt > self.dt_fine * (1 + 1e-9):
            self._next = max(self.dt_fine, outcome.dt * max(factor, 0.2))
            return False
        self._next = float(np.clip(outcome.dt * max(factor, 0.2), self.dt_fine, self.dt_coarse))
        return True


@dataclass
class LiveSchedule:
    """Fine steps while anything happens, coarse ones while the rod tip and the line are quiet.

    Eq. (67) needs the stop time in advance; a live line does not know it. This schedule
    decides from the state and the rod-tip motion alone, so the same input gives the same
    steps. A step is *quiet* when the rod tip moves slower than ``quiet_tip_speed`` (m/s)
    all through it (read every ``dt_fine``) and no point of the line turns faster than
    ``quiet_turn_rate`` (rad/s) over it (:attr:`StepOutcome.turn_rate`). After
    ``quiet_time`` s of quiet steps the step is ``dt_coarse``, provided the rod tip is also
    still all through that coarse step; any step that is not quiet brings ``dt_fine`` back
    for the next one. So the stroke, the stop, the loop and the turnover are stepped fine
    (the rod tip moves, the line turns fast), and a line hanging after a cast or laid out
    between casts coarse. A rod tip that starts to move is seen before the coarse step over
    it is taken: a live driver takes a step only once its input covers it.
    """

    dt_fine: float
    dt_coarse: float
    quiet_tip_speed: float = 0.1  # m/s
    quiet_turn_rate: float = 20.0  # rad/s
    quiet_time: float = 0.5  # s
    _quiet_since: float | None = field(default=None, init=False)
    _step: tuple[float, bool] = field(default=(0.0, False), init=False)

    def reset(self) -> None:
        """Start again fine, with no quiet behind."""
        self._quiet_since, self._step = None, (0.0, False)

    def _tip_still(self, t: float, span: float, rod_tip: RodTipMotion) -> bool:
        """Whether the rod tip moves slower than quiet_tip_speed from ``t`` over ``span`` s."""
        n = max(1, math.ceil(span / self.dt_fine - 1e-9))
        for k in range(n + 1):  # scalar arithmetic: this runs before every live step
            vx, vz = rod_tip.velocity(t + span * k / n)
            if not math.hypot(vx, vz) < self.quiet_tip_speed:  # a NaN moves
                return False
        return True

    def propose(self, t: float, rod_tip: RodTipMotion) -> float:
        """Step size (s) for a step starting at ``t``."""
        quiet_long = self._quiet_since is not None and t - self._quiet_since >= self.quiet_time
        if quiet_long and self._tip_still(t, self.dt_coarse, rod_tip):
            self._step = (t, True)
            return self.dt_coarse
        self._step = (t, self._tip_still(t, self.dt_fine, rod_tip))
        return self.dt_fine

    def accept(self, outcome: StepOutcome) -> bool:
        """Note whether the step was quiet; steps are always accepted."""
        start, tip_still = self._step
        if tip_still and outcome.turn_rate <= self.quiet_turn_rate:
            if self._quiet_since is None:
                self._quiet_since = start
        else:
            self._quiet_since = None
        return True
