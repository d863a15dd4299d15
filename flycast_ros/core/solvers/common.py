"""What both boundary-value solvers share: the discretisation in s, the stopping rule, results."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flycast_ros.core.model import LineModel
from flycast_ros.core.time_scheme import TimeDerivatives

# Magnitudes below which a component counts as zero in the relative change (66):
# v (m/s), theta (rad), kappa (1/m), f (N). Components pass through zero, so the
# paper's plain relative change needs this guard.
DEFAULT_FLOORS = (0.01, 1e-3, 0.1, 1e-3)


@dataclass(frozen=True)
class NewtonSettings:
    """Stopping rule and budget of the nonlinear iteration."""

    # The paper's De (66) is 0.05; 1e-4 moves the benchmark line by < 1e-7 m against 1e-6 and
    # saves 12 % of the iterations, 0.05 moves it by 1.2 cm (benchmarks/results/tolerance_study.md)
    tolerance: float = 1e-4
    max_iterations: int = 12
    floors: tuple[float, float, float, float] = DEFAULT_FLOORS

    def floor_vector(self) -> np.ndarray:
        """Floors per unknown [6] in the order of eq. (45)."""
        fv, ft, fk, ff = self.floors
        return np.array([fv, fv, ft, fk, ff, ff])


@dataclass
class SolveResult:
    """Outcome of one boundary-value solve.

    y: [nn, 6] the last iterate; converged: the relative change fell below the tolerance
    with finite values; iterations: linear solves done; change: the last relative change (66).
    """

    y: np.ndarray
    converged: bool
    iterations: int
    change: float
    notes: dict = field(default_factory=dict)


def relative_change(y_new: np.ndarray, y_old: np.ndarray, floors: np.ndarray) -> float:
    """Eq. (66) guarded: max over nodes and components of |y - y*| / (|y*| + floor)."""
    return float(np.max(np.abs(y_new - y_old) / (np.abs(y_old) + floors)))


def interval_residual(model: LineModel, y: np.ndarray, td: TimeDerivatives, jacobian: bool = True):
    """Trapezoidal box scheme in s on every interval: R_j = y_{j+1} - y_j - h/2 (F_j + F_{j+1}).

    Returns R [nn-1, 6] and, if ``jacobian``, the blocks dR_j/dy_j and dR_j/dy_{j+1},
    each [nn-1, 6, 6]. Second-order accurate in ds. Both solvers solve exactly these
    equations, so they must agree to the Newton tolerance.
    """
    h = model.grid.ds
    if not jacobian:
        F = model.rhs(y, td, jacobian=False)
        return y[1:] - y[:-1] - 0.5 * h * (F[:-1] + F[1:])
    F, J = model.rhs(y, td)
    R = y[1:] - y[:-1] - 0.5 * h * (F[:-1] + F[1:])
    eye = np.eye(y.shape[1])
    return R, -eye - 0.5 * h * J[:-1], eye - 0.5 * h * J[1:]
