"""The paper's boundary-value algorithm, eqs. (53)-(66) and Appendix A: shooting with suppression.

It solves exactly the discrete equations of
:func:`~flycast_ros.core.solvers.common.interval_residual` (the trapezoidal box scheme in s),
the rod-tip conditions and the fly conditions, as :class:`BandedSolver` does, so the two agree
to the Newton tolerance; only the linear solve of each Newton iteration differs.

Linearisation (53)-(58). About the iterate y*, with ``A = J(y*)``, ``B = F(y*) - A y*``, the
box equations become the implicit trapezoidal rule of the linear ODE (56),
``(I - h/2 A_{j+1}) y_{j+1} = (I + h/2 A_j) y_j + h/2 (B_j + B_{j+1})``. It is marched for the
correction ``e = y - y*``, ``(I - h/2 A_{j+1}) e_{j+1} = (I + h/2 A_j) e_j - R_j(y*)``: the same
linear system (subtract the identity satisfied by y* itself), whose forcing is the box
residual. That residual vanishes as Newton converges, so the march's round-off stays
proportional to the correction instead of to y (the y form carries terms such as
``c theta ~ 1e4`` that cancel). The transfer maps ``e_{j+1} = T_j e_j + g_j`` of all intervals
come from one batched ``np.linalg.solve``; the march is then one 7x7 by 7x4 product per node,
applied to the affine basis ``[e_p | E_h]`` (the particular and the three homogeneous
solutions of eq. 59) carried with a constant row ``[1, 0, 0, 0]`` (``[[T_j, g_j], [0, 1]]``).

Rod-tip start, how (61)-(63) are read. The rod tip prescribes v1, v2, kappa (36)-(38);
theta(0), f1(0), f2(0) are the three unknowns. The paper starts the particular solution
from ``[g1, g2, 0, 0, 0, 0]`` and the homogeneous ones from unit vectors in theta, f1, f2. That
satisfies the linearised conditions only if g does not depend on theta(0); here
``g = L(theta(0)) V`` does, and :meth:`LineModel.rod_tip_condition` linearises consistently,
``C0 y(0) + D0 = 0`` with ``D0 = r0 - C0 y0*`` and theta column ``(-g2, g1, 0)``. So (61) is
read as: the particular's unknown rows (theta, f1, f2) start at prescribed values (by default
those of the iterate, i.e. a zero correction) and its rows (v1, v2, kappa) are solved from
``C0 y_p(0) + D0 = 0``; (62, 63) as: the three homogeneous starts span the null space of C0,
parametrised by their (theta, f1, f2) rows ``diag(p1, p2, p3)``, the (v1, v2, kappa) rows being
``-C0[:, known]^-1 C0[:, free] diag(p)``. The theta start is thus
``p1 (g2, -g1, 1, 0, 0, 0)``, the paper's unit vector when V = 0. Every ``y_p + Y_h beta``
satisfies the rod-tip conditions, as the paper requires.

Suppression (Appendix A, A.1-A.7). With ``S`` the rows (theta, f1, f2), ``[H] = S Y_h`` and
``h0 = S y_p``, the coefficients ``alpha_k = [H]^-1 (p_k - h_k)`` (A.5) give
``y_p' = y_p + Y_h alpha_0`` and ``Y_h' = Y_h [H]^-1 diag(p)`` (A.6, A.7), whose monitored rows
equal the limits. That is the affine change of basis ``[y_p' | Y_h'] = [y_p | Y_h] E``,
``E = [[1, 0], [alpha_0, [H]^-1 diag(p)]]``, which leaves the solution set unchanged. The
matrices E are kept; once beta is found at s = l from the fly conditions (64, 65),
``beta = -[Cl Y_h(l)]^-1 (Cl y_p(l) + Dl)``, the earlier segments' coefficients follow by
back-substitution, ``[1, b_k] = E_k [1, b_k+1]``, and y is rebuilt on every segment.

Default spacing, 0.05 m. The homogeneous solutions grow like ``exp(lambda s)``. For this line
two growing modes form a complex pair with ``Re lambda`` from ``EJ k^4 - T k^2 + mu c^2 = 0``:
``(mu c^2/EJ)^(1/4) / sqrt(2)`` when inertia dominates (c = 1/(gamma dt); 131 /m in the belly
at dt = 0.2 ms) and ``sqrt(T/EJ)`` when tension does (the notes' bending length); the third
growing mode is slow (|Re| < 10 /m). Over the whole benchmark cast the fast rate peaks at
161 /m (at dt_f, tension <= 1.1 N), so across 5 m the fast pair outgrows the slow mode by
~e^700: the basis degenerates numerically (and at smaller dt overflows) long before s = l.
Between suppression points the ratio is ``G = exp(lambda ds_supp)`` and the slow directions
keep about ``16 - log10 G`` digits (``suppression_cond`` in the notes measures G). Keeping
``G <= 1e7``, i.e. 9 digits, three orders below the Newton tolerance 1e-6, with a margin of
about two on the rate (300 /m, which also covers ``sqrt(T/EJ)`` for T = 5 N in the belly or a
step ~3 times finer than dt_f) gives ``ds_supp = ln(1e7) / 300 = 0.054 m``, rounded down to
0.05 m (15 intervals at ds = 3.3 mm, 2 at ds = 0.02 m). The discrete march amplifies a mode by
``|(1 + x)/(1 - x)|`` per interval, ``x = h lambda / 2``: more than ``exp(h lambda)`` as x
nears 1, where a real mode makes ``I - h/2 A`` nearly singular. That is why the spacing is not
widened at coarse grids: at ds = 0.02 m single intervals amplified by up to 1.6e4 in the cast.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack as scipy_lapack

from flycast_ros.core.model import F1, F2, KAPPA, N_UNKNOWNS, THETA, V1, V2, LineModel
from flycast_ros.core.solvers.collocation import Box
from flycast_ros.core.solvers.common import (
    NewtonSettings,
    SolveResult,
    apply_update,
    interval_residual,
)
from flycast_ros.core.time_scheme import TimeDerivatives

_FREE = np.array([THETA, F1, F2])  # unknown at s = 0, monitored for suppression (A.1, A.2)
_KNOWN = np.array([V1, V2, KAPPA])  # prescribed at s = 0 by (36)-(38)
_ORDER = np.concatenate((_KNOWN, _FREE))
# Rows of the march's 7-row basis: prescribed at s = 0, the constant (index 6), monitored.
_LAYOUT = np.concatenate((_KNOWN, [N_UNKNOWNS], _FREE))
_UNKNOWN_ROWS = np.array([0, 1, 2, 4, 5, 6])  # the rows of _LAYOUT holding _ORDER
_DGESV = scipy_lapack.dgesv  # 3x3 solves at suppression points, without numpy's overhead


@dataclass(frozen=True)
class ShootingSolver:
    """Newton's method, each linear problem solved by marching from s = 0 with suppression.

    ``suppression_spacing`` (m): distance between suppression points, rounded down to whole
    intervals (``math.inf``: no suppression); ``suppression_spacing_nodes`` (intervals), if
    given, overrides it. ``particular_limits`` (rad, N, N): p0 of (A.3), the values the
    particular solution's (theta, f1, f2) are reset to at s = 0 and at every suppression point;
    None (default) takes the current iterate's values there, so that the particular is the
    iterate and beta the Newton correction (best round-off). ``homogeneous_limits`` (rad, N, N):
    p1, p2, p3 of (A.3). ``max_theta_step`` (rad) damps large updates as in BandedSolver.
    """

    newton: NewtonSettings = NewtonSettings()
    suppression_spacing: float = 0.05
    suppression_spacing_nodes: int | None = None
    particular_limits: tuple[float, float, float] | None = None
    homogeneous_limits: tuple[float, float, float] = (1.0, 1.0, 1.0)
    max_theta_step: float = 0.5

    name = "shooting"
    discretisation = Box()  # it solves the box scheme's equations
    graded_grids = False  # its suppression points are counted in ds

    def spacing_nodes(self, ds: float) -> int:
        """Intervals between suppression points on a grid of spacing ``ds`` (m); 0: none."""
        if self.suppression_spacing_nodes is not None:
            if self.suppression_spacing_nodes < 1:
                raise ValueError("suppression_spacing_nodes must be >= 1")
            return int(self.suppression_spacing_nodes)
        if not self.suppression_spacing > 0:
            raise ValueError("suppression_spacing must be > 0 (math.inf: no suppression)")
        if math.isinf(self.suppression_spacing):
            return 0
        return max(1, math.floor(self.suppression_spacing / ds + 1e-9))

    def solve(
        self,
        model: LineModel,
        td: TimeDerivatives,
        tip_velocity: np.ndarray,
        y_guess: np.ndarray,
    ) -> SolveResult:
        """Solve the step's two-point problem from ``y_guess`` [nn, 6].

        ``tip_velocity`` [2]: the rod tip's inertial velocity (paper frame). ``notes`` of the
        result, from the last march: ``suppression_points``; ``suppression_cond``, the largest
        condition number of the monitored block [H] met at a suppression point (with equal
        limits p, the growth G between points); ``fly_cond``, that of ``Cl Y_h(l)`` in (65).
        The march kept about 16 - log10 of them digits. ``reason`` on failure: "non-finite"
        (the march overflowed), "singular (...)" (a LAPACK solve failed), "budget".
        """
        self.discretisation.check(model)
        y = y_guess.copy()
        nn = y.shape[0]
        floors = self.newton.floor_vector()
        step = self.spacing_nodes(model.grid.ds)
        points = np.arange(step, nn - 1, step) if step else np.zeros(0, dtype=int)
        work = _Workspace(nn, len(points))
        change = np.inf
        for iteration in range(1, self.newton.max_iterations + 1):
            try:
                with np.errstate(all="ignore"):
                    e = self._correction(model, td, tip_velocity, y, points, work)
            except np.linalg.LinAlgError as err:
                return SolveResult(y, False, iteration, np.inf, work.notes(f"singular ({err})"))
            if e is None or not np.all(np.isfinite(e)):
                return SolveResult(y, False, iteration, np.inf, work.notes("non-finite"))
            y_new = np.empty_like(y)
            turn, change = apply_update(y, -e, self.max_theta_step, floors, y_new)
            y = y_new
            if change < self.newton.tolerance and turn <= self.max_theta_step:
                return SolveResult(y, True, iteration, change, work.notes())
        return SolveResult(y, False, self.newton.max_iterations, change, work.notes("budget"))

    def _correction(self, model, td, tip_velocity, y, points, work):
        """The Newton correction e [nn, 6] of iterate ``y`` (None on overflow): one march.

        Each node carries the affine basis as a 7x4 matrix, rows in ``_LAYOUT`` order
        (v1, v2, kappa, 1, theta, f1, f2), columns (particular, three homogeneous): the rows
        prescribed at s = 0, the constant row [1, 0, 0, 0], the monitored rows. Rows 3:7 are
        then the 4x4 block ``Z = [[1, 0], [h0, H]]`` and the recombination of (A.4)-(A.7) is
        ``E = Z^-1 [[1, 0], [p0, diag(p)]]``: one 4x4 solve per suppression point.
        """
        nn = y.shape[0]
        work.Z[:] = np.nan
        work.fly_block = np.full((3, 3), np.nan)
        R, left, right = interval_residual(model, y, td)
        # right_j e_{j+1} = -left_j e_j - R_j  ->  e_{j+1} = T_j e_j + g_j.
        aug = np.zeros((nn - 1, N_UNKNOWNS + 1, N_UNKNOWNS + 1))
        aug[:, :N_UNKNOWNS] = np.linalg.solve(right, -np.concatenate((left, R[:, :, None]), 2))
        aug[:, N_UNKNOWNS, N_UNKNOWNS] = 1.0
        phi = aug[:, _LAYOUT[:, None], _LAYOUT[None, :]]  # [nn-1, 7, 7], C-contiguous copy
        r0, C0 = model.rod_tip_condition(y[0], tip_velocity)
        rl, Cl = model.fly_condition(y[-1], td)
        p_h = np.diag(np.asarray(self.homogeneous_limits, dtype=float))
        if self.particular_limits is None:
            target = np.zeros((nn, 3))  # the particular keeps the iterate's (theta, f1, f2)
        else:
            target = np.asarray(self.particular_limits, dtype=float) - y[:, _FREE]
        W = work.W
        # (61)-(63): monitored rows prescribed, the others from C0 e(0) + r0 = 0 (particular)
        # and C0 e(0) = 0 (homogeneous).
        W[0, 4:, 0], W[0, 4:, 1:] = target[0], p_h
        ck = C0[:, _KNOWN]
        W[0, :3] = np.linalg.solve(ck, -C0[:, _FREE] @ W[0, 4:])
        W[0, :3, 0] -= np.linalg.solve(ck, r0)
        goal = work.goal
        goal[:, 1:, 0], goal[:, 1:, 1:] = target[points], p_h
        bounds = [0, *points.tolist(), nn - 1]  # Python ints: numpy ints slice slowly
        Z, Es, tmp = work.Z, work.E, work.tmp
        dot, dgesv = np.dot, _DGESV
        for k in range(len(bounds) - 1):
            a, b = bounds[k], bounds[k + 1]
            for p, x, out in zip(phi[a:b], W[a:b], W[a + 1 : b + 1], strict=True):
                dot(p, x, out=out)  # the march, on all four columns at once
            if k == len(points):
                break
            wb = W[b]  # suppression point: E = Z^-1 goal, [y_p' | Y_h'] = [y_p | Y_h] E
            Z[k] = wb[3:]
            Es[k], info = dgesv(Z[k], goal[k])[2:]
            if info != 0:
                raise np.linalg.LinAlgError(f"suppression block singular at node {b}")
            Es[k, 0] = (1.0, 0.0, 0.0, 0.0)  # exact in theory; keeps the constant row exact
            dot(wb, Es[k], out=tmp)
            wb[:] = tmp
        wl = W[-1, _UNKNOWN_ROWS]  # [6, 4], unknowns in _ORDER
        if not np.all(np.isfinite(wl)):
            return None
        # Fly end (64, 65): beta = -[Cl Y_h(l)]^-1 (Cl y_p(l) + Dl).
        CW = Cl[:, _ORDER] @ wl
        work.fly_block = CW[:, 1:]
        coef = work.coef
        coef[-1, 1:] = np.linalg.solve(CW[:, 1:], -(CW[:, 0] + rl))
        # Back-substitution over segments: [1, b_k] = E_k [1, b_k+1].
        for E, c_in, c_out in zip(Es[::-1], coef[:0:-1], coef[-2::-1], strict=True):
            dot(E, c_in, out=c_out)
        seg = np.minimum(np.arange(nn) // max(bounds[1], 1), len(points))
        e = np.empty((nn, N_UNKNOWNS))
        e[:, _ORDER] = np.einsum("jik,jk->ji", W[:, _UNKNOWN_ROWS], coef[seg])
        return e


class _Workspace:
    """Arrays of one solve, reused by every iteration."""

    def __init__(self, nn: int, n_points: int) -> None:
        self.W = np.empty((nn, N_UNKNOWNS + 1, 4))
        self.W[0, 3] = (1.0, 0.0, 0.0, 0.0)
        self.Z = np.full((n_points, 4, 4), np.nan)
        self.E = np.zeros((n_points, 4, 4))
        self.goal = np.zeros((n_points, 4, 4))
        self.goal[:, 0, 0] = 1.0
        self.coef = np.zeros((n_points + 1, 4))
        self.coef[-1, 0] = 1.0
        self.tmp = np.empty((N_UNKNOWNS + 1, 4))
        self.fly_block = np.full((3, 3), np.nan)

    def notes(self, reason: str | None = None) -> dict:
        """Diagnostics of the last march, and the failure reason if any."""
        sup, fly = np.inf, np.inf
        H = self.Z[:, 1:, 1:]
        with np.errstate(all="ignore"):
            if len(H) == 0:
                sup = 0.0
            elif np.all(np.isfinite(H)):
                sup = float(np.max(np.linalg.cond(H)))
            if np.all(np.isfinite(self.fly_block)):
                fly = float(np.linalg.cond(self.fly_block))
        out = {"suppression_points": len(H), "suppression_cond": sup, "fly_cond": fly}
        if reason is not None:
            out["reason"] = reason
        return out
