"""Time-step schedules: fixed, the paper's coarse/fine transition (67), and an adaptive one."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flycast_ros.core.rod_tip import RodTipMotion


@dataclass(frozen=True)
class StepOutcome:
    """What a schedule learns from a solved step: its size (s), Newton iterations, and the
    largest differences between the converged state and the Taylor predictor, in theta (rad)
    and in inertial velocity (m/s)."""

    dt: float
    iterations: int
    theta_error: float
    velocity_error: float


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

    dt_coarse: float = 0.0075
    dt_fine: float = 0.0002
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
