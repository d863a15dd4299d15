"""Global Newton solver: the box-scheme equations of the whole line in one banded system.

Unknowns are ordered node by node, z = y.reshape(-1) (6 nn values). Rows: the three rod-tip
conditions, then six equations per interval, then the three fly conditions. Every row
touches at most two neighbouring nodes, so the Jacobian has 8 sub- and 8 super-diagonals
and each Newton iteration costs O(nn) with LAPACK's banded LU.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded

from flycast_ros.core.model import N_UNKNOWNS, THETA, LineModel
from flycast_ros.core.solvers.common import (
    NewtonSettings,
    SolveResult,
    interval_residual,
    relative_change,
)
from flycast_ros.core.time_scheme import TimeDerivatives

_BAND = 8  # lower = upper bandwidth of the Jacobian
_K = np.arange(N_UNKNOWNS)
_C12 = np.arange(2 * N_UNKNOWNS)
_C6 = np.arange(N_UNKNOWNS)


@dataclass(frozen=True)
class BandedSolver:
    """Newton's method on the discretised problem, banded LU per iteration.

    ``max_theta_step`` (rad) scales down any Newton update that turns a node by more,
    which keeps the first iterations of a violent step from jumping to a far branch.
    """

    newton: NewtonSettings = NewtonSettings()
    max_theta_step: float = 0.5

    name = "banded"

    def solve(
        self,
        model: LineModel,
        td: TimeDerivatives,
        tip_velocity: np.ndarray,
        y_guess: np.ndarray,
    ) -> SolveResult:
        """Solve the step's two-point problem from ``y_guess`` [nn, 6].

        ``tip_velocity`` [2]: the rod tip's inertial velocity (paper frame), m/s.
        """
        y = y_guess.copy()
        nn = y.shape[0]
        floors = self.newton.floor_vector()
        ab = np.zeros((2 * _BAND + 1, N_UNKNOWNS * nn))
        # Band-storage indices (scipy: ab[u + i - j, j] = a[i, j]) of the interval blocks.
        band_rows = (_BAND + 3) + _K[:, None] - _C12[None, :]  # [6, 12]
        cols = N_UNKNOWNS * np.arange(nn - 1)[:, None, None] + _C12[None, None, :]  # [nn-1,1,12]
        change = np.inf
        for iteration in range(1, self.newton.max_iterations + 1):
            R, left, right = interval_residual(model, y, td)
            r0, C0 = model.rod_tip_condition(y[0], tip_velocity)
            rl, Cl = model.fly_condition(y[-1], td)
            rhs = np.concatenate((r0, R.reshape(-1), rl))
            ab[:] = 0.0
            ab[band_rows[None], cols] = np.concatenate((left, right), axis=2)
            ab[_BAND + np.arange(3)[:, None] - _C6[None, :], _C6[None, :]] = C0
            last = N_UNKNOWNS * (nn - 1)
            ab[(_BAND + 3) + np.arange(3)[:, None] - _C6[None, :], last + _C6[None, :]] = Cl
            try:
                dz = solve_banded((_BAND, _BAND), ab, rhs, check_finite=False)
            except (np.linalg.LinAlgError, ValueError):
                return SolveResult(y, False, iteration, np.inf, {"reason": "singular"})
            dy = dz.reshape(nn, N_UNKNOWNS)
            if not np.all(np.isfinite(dy)):
                return SolveResult(y, False, iteration, np.inf, {"reason": "non-finite"})
            turn = np.max(np.abs(dy[:, THETA]))
            if turn > self.max_theta_step:
                dy *= self.max_theta_step / turn
            y_new = y - dy
            change = relative_change(y_new, y, floors)
            y = y_new
            if change < self.newton.tolerance and turn <= self.max_theta_step:
                return SolveResult(y, True, iteration, change)
        return SolveResult(y, False, self.newton.max_iterations, change, {"reason": "budget"})
