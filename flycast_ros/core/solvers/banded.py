"""Global Newton solver: the box-scheme equations of the whole line in one banded system.

Rows: the three rod-tip conditions, then six equations per interval, then the three fly
conditions; unknowns node by node. Every row touches at most two neighbouring nodes, so the
Jacobian is banded and each Newton iteration costs O(nn) with LAPACK's banded LU (``gbtrf``,
``gbtrs``, called directly on a preallocated buffer).

Only the structurally non-zero entries of dF/dy enter (:data:`~flycast_ros.core.model.
JACOBIAN_PATTERN`), so the order of the unknowns within a node and of the equations within
an interval sets the bandwidth. The order used here (unknowns V1, V2, F1, KAPPA, THETA, F2;
equations V1, V2, F1, F2, THETA, KAPPA) gives 5 sub- and 6 super-diagonals instead of the
8 and 8 of the natural order with dense blocks, which cuts the LU's work per column from
8 x 16 to 5 x 11 multiply-adds. Same system, so the same solution to round-off.

In LAPACK's band storage (Fortran order, ``ab[kl + ku + r - c, c] = A[r, c]``) one entry of
the pattern sits at a fixed offset plus 6 * ldab per node, so every entry of every node is
written by one strided copy; the rest of the band (zeros and the identity of the box
scheme) comes from a template copied in before each assembly, since the LU overwrites it.
The buffers are kept per thread and per node count.

Factorisations are reused (a chord, or modified Newton, iteration): the LU of the last
Jacobian is kept with the buffers and used for further iterations, within the step and into
the next steps, while the iteration contracts fast enough
(:func:`~flycast_ros.core.solvers.common.newton_iterate`). A back substitution costs about
a third of a factorisation, and the residual alone about a third of the residual with its
Jacobian.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import get_lapack_funcs

from flycast_ros.core.model import (
    F1,
    F2,
    JACOBIAN_PATTERN,
    KAPPA,
    N_UNKNOWNS,
    THETA,
    V1,
    V2,
    LineModel,
)
from flycast_ros.core.solvers.collocation import Box
from flycast_ros.core.solvers.common import ReusingNewtonSolver, SolveResult, newton_iterate
from flycast_ros.core.time_scheme import TimeDerivatives

# Position of unknown p within its node's six columns, and of interval equation k within
# its interval's six rows (see the module docstring).
_COLUMN = np.array([0, 1, 4, 3, 2, 5])  # V1 V2 THETA KAPPA F1 F2 -> column
_ROW = np.array([0, 1, 4, 5, 2, 3])  # equation V1 V2 THETA KAPPA F1 F2 -> row
# Non-zero entries (condition, unknown) of LineModel.rod_tip_condition / fly_condition.
TIP_PATTERN = ((0, V1), (0, THETA), (1, V2), (1, THETA), (2, KAPPA))
FLY_PATTERN = ((0, V1), (0, V2), (0, THETA), (0, F1), (1, V1), (1, V2), (1, THETA), (1, F2),
               (2, KAPPA))  # fmt: skip
_BLOCK = tuple(sorted(set(JACOBIAN_PATTERN) | {(p, p) for p in range(N_UNKNOWNS)}))


def _bandwidths() -> tuple[int, int]:
    """(kl, ku) of the ordering: r - c over every entry that can be non-zero."""
    offsets = [3 + _ROW[i] - _COLUMN[k] for i, k in _BLOCK]  # interval j, node j
    offsets += [3 + _ROW[i] - 6 - _COLUMN[k] for i, k in _BLOCK]  # interval j, node j + 1
    offsets += [m - _COLUMN[k] for m, k in TIP_PATTERN]
    offsets += [3 + m - _COLUMN[k] for m, k in FLY_PATTERN]  # rows 6 nn - 3 + m, node nn - 1
    return max(offsets), -min(offsets)


KL, KU = _bandwidths()
_LDAB = 2 * KL + KU + 1  # band storage rows gbtrf needs (kl extra for the LU's fill-in)
_GBTRF, _GBTRS = get_lapack_funcs(("gbtrf", "gbtrs"), (np.zeros((1, 1)),))


def _flat(r, c):
    """Index into the Fortran-order band buffer of matrix entry (r, c)."""
    return c * _LDAB + KL + KU + r - c


class _Workspace:
    """Preallocated buffers of one node count: F, J, the band and its template, the rhs."""

    def __init__(self, nn: int) -> None:
        n = N_UNKNOWNS * nn
        self.nn = nn
        self.F = np.empty((nn, N_UNKNOWNS))
        self.J = np.zeros((nn, N_UNKNOWNS, N_UNKNOWNS))  # entries off the pattern stay 0
        self.flat = np.zeros(_LDAB * n)
        self.ab = self.flat.reshape(n, _LDAB).T  # [ldab, n], Fortran order: LAPACK copies nothing
        self.template = np.zeros(_LDAB * n)
        step = N_UNKNOWNS * _LDAB  # one node further along the band
        # Strided views, one per pattern entry (i, k): dR_j/dy_j (nodes 0..nn-2, interval j)
        # and dR_{j-1}/dy_j (nodes 1..nn-1, interval j - 1).
        self.left, self.right = [], []
        for i, k in JACOBIAN_PATTERN:
            a = _flat(3 + _ROW[i], _COLUMN[k])
            b = _flat(3 + _ROW[i], 6 + _COLUMN[k])  # interval 0, node 1
            self.left.append(self.flat[a : a + step * (nn - 1) : step])
            self.right.append(self.flat[b : b + step * (nn - 1) : step])
        for p in range(N_UNKNOWNS):  # the identity of y_{j+1} - y_j
            a = _flat(3 + _ROW[p], _COLUMN[p])
            b = _flat(3 + _ROW[p], 6 + _COLUMN[p])
            self.template[a : a + step * (nn - 1) : step] = -1.0
            self.template[b : b + step * (nn - 1) : step] = 1.0
        self.tip_rows, self.tip_cols = np.array(TIP_PATTERN).T
        self.tip_index = _flat(self.tip_rows, _COLUMN[self.tip_cols])
        self.fly_rows, self.fly_cols = np.array(FLY_PATTERN).T
        self.fly_index = _flat(
            n - 3 + self.fly_rows, N_UNKNOWNS * (nn - 1) + _COLUMN[self.fly_cols]
        )
        self.rhs = np.empty(n)
        self.rhs_rows = self.rhs[3:-3].reshape(nn - 1, N_UNKNOWNS)
        self.row_order = np.argsort(_ROW)  # rhs_rows[:, m] = R[:, row_order[m]]
        self.R = np.empty((nn - 1, N_UNKNOWNS))
        self.Fsum = np.empty((nn - 1, N_UNKNOWNS))
        self.diag = np.empty(nn)
        # The LU factors in ``ab`` are those of ``factors_of``'s Jacobian (None: not valid).
        self.ipiv: np.ndarray | None = None
        self.factors_of: LineModel | None = None


def assemble(
    ws: _Workspace,
    model: LineModel,
    y: np.ndarray,
    td: TimeDerivatives,
    tip_velocity: np.ndarray,
    jacobian: bool = True,
) -> None:
    """Residual (into ``ws.rhs``) and, if ``jacobian``, the Jacobian (into the band ``ws.ab``)
    of the whole system; without it the band (holding the LU factors) is left alone.

    The same equations, and the same floating-point operations, as
    :func:`~flycast_ros.core.solvers.common.interval_residual` with the end conditions of
    :class:`~flycast_ros.core.model.LineModel`, in one pass.
    """
    h = model.grid.ds
    F, J = ws.F, ws.J
    model.rhs_into(y, td, F, J if jacobian else None)
    # R_j = y_{j+1} - y_j - h/2 (F_j + F_{j+1})
    np.add(F[:-1], F[1:], out=ws.Fsum)
    ws.Fsum *= 0.5 * h
    np.subtract(y[1:], y[:-1], out=ws.R)
    ws.R -= ws.Fsum
    np.take(ws.R, ws.row_order, axis=1, out=ws.rhs_rows)
    r0, C0 = model.rod_tip_condition(y[0], tip_velocity)
    rl, Cl = model.fly_condition(y[-1], td)
    ws.rhs[:3] = r0
    ws.rhs[-3:] = rl
    if not jacobian:
        return
    # Band: dR_j/dy_j = -I - h/2 J_j, dR_{j-1}/dy_j = I - h/2 J_j.
    np.copyto(ws.flat, ws.template)
    scale = -0.5 * h
    for (i, k), left, right in zip(JACOBIAN_PATTERN, ws.left, ws.right, strict=True):
        if i == k:
            np.multiply(J[:, i, k], scale, out=ws.diag)
            np.subtract(ws.diag[:-1], 1.0, out=left)
            np.add(ws.diag[1:], 1.0, out=right)
        else:
            np.multiply(J[:-1, i, k], scale, out=left)
            np.multiply(J[1:, i, k], scale, out=right)
    ws.flat[ws.tip_index] = C0[ws.tip_rows, ws.tip_cols]
    ws.flat[ws.fly_index] = Cl[ws.fly_rows, ws.fly_cols]


@dataclass(frozen=True)
class BandedSolver(ReusingNewtonSolver):
    """Newton's method on the discretised problem, LAPACK's banded LU, factorisations reused."""

    name = "banded"
    discretisation = Box()  # the box scheme only: its band pattern is built in
    graded_grids = False  # one spacing: LineGrid.ds

    def workspace_type(self) -> type[_Workspace]:
        """Buffers of :func:`assemble` and the band."""
        return _Workspace

    def iterate(
        self,
        ws: _Workspace,
        model: LineModel,
        td: TimeDerivatives,
        tip_velocity: np.ndarray,
        y: np.ndarray,
        factors_valid: bool,
    ) -> SolveResult:
        """:func:`newton_iterate` with :meth:`linear_algebra`."""
        factorise, update = self.linear_algebra(ws, model, td, tip_velocity)
        return newton_iterate(y, factorise, update, self.newton, self.max_theta_step,
                              self.reuse_factors, factors_valid)  # fmt: skip

    def linear_algebra(self, ws: _Workspace, model: LineModel, td: TimeDerivatives,
                       tip_velocity: np.ndarray):  # fmt: skip
        """Factorise with ``gbtrf`` on the assembled band, update with ``gbtrs``."""
        nn = ws.nn

        def factorise(y: np.ndarray) -> bool:
            ws.factors_of = None
            assemble(ws, model, y, td, tip_velocity)
            _, ws.ipiv, info = _GBTRF(ws.ab, KL, KU, overwrite_ab=1)
            ws.factors_of = model if info == 0 else None
            return info == 0

        def update(y: np.ndarray, fresh: bool) -> np.ndarray:
            if not fresh:  # factorise() assembled the residual at this iterate already
                assemble(ws, model, y, td, tip_velocity, jacobian=False)
            dz, _ = _GBTRS(ws.ab, KL, KU, ws.rhs, ws.ipiv, overwrite_b=1)
            return np.take(dz.reshape(nn, N_UNKNOWNS), _COLUMN, axis=1)  # dy[j, p] = dz[6j + col p]

        return factorise, update
