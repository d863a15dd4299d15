"""Discretisations in s of the two-point problem dy/ds = F(y): the box scheme and Hermite-Simpson.

Both couple neighbouring nodes only, so both give the same two-node block structure that
:mod:`~flycast_ros.core.solvers.block` eliminates: on every interval j a residual R_j [6]
and its blocks A_j = dR_j/dy_j, B_j = dR_j/dy_{j+1} [6, 6].

- :class:`Box`: the trapezoidal rule, ``R_j = y_{j+1} - y_j - h/2 (F_j + F_{j+1})``, the
  discrete equations of the paper's linearised march (56) (see
  :mod:`~flycast_ros.core.solvers.shooting`). Second order in h.
- :class:`HermiteSimpson` (three-stage Lobatto IIIA collocation): every interval has a
  midpoint, ``y_m = (y_j + y_{j+1}) / 2 + h/8 (F_j - F_{j+1})`` (the cubic Hermite
  interpolant), and ``R_j = y_{j+1} - y_j - h/6 (F_j + 4 F(y_m) + F_{j+1})`` (Simpson's rule).
  Fourth order in h, for two evaluations of F per interval. The midpoints are points of the
  model's grid like the nodes (a grid of 2 nn - 1 points at spacing h/2: even points are the
  nodes, odd points the midpoints), so they carry their own section properties and time
  history, and the solution is the line at all 2 nn - 1 points. Only the nodes are unknowns
  of Newton's method; the midpoints follow from them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from flycast_ros.core.model import JACOBIAN_PATTERN, N_UNKNOWNS, LineModel, rhs_nodes
from flycast_ros.core.time_scheme import TimeDerivatives

_N = N_UNKNOWNS


def _row_entries(pattern: tuple[tuple[int, int], ...]) -> tuple[np.ndarray, np.ndarray]:
    """dF/dy's pattern by rows: the columns [m] of row i are cols[start[i]:start[i + 1]]."""
    rows = [sorted(k for r, k in pattern if r == i) for i in range(_N)]
    start = np.cumsum([0] + [len(r) for r in rows])
    return start.astype(np.int64), np.array([k for r in rows for k in r], dtype=np.int64)


def _product_terms(
    pattern: tuple[tuple[int, int], ...],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The entries (i, k) [m, 2] of a product of two matrices of dF/dy's pattern that can be
    non-zero, and for each the inner indices p of its non-zero terms, in increasing order:
    entry e sums over inner[start[e]:start[e + 1]]."""
    entries, inner = [], []
    for i in range(_N):
        for k in range(_N):
            terms = [p for p in range(_N) if (i, p) in pattern and (p, k) in pattern]
            if terms:
                entries.append((i, k))
                inner.append(terms)
    start = np.cumsum([0] + [len(t) for t in inner])
    return (np.array(entries, dtype=np.int64), start.astype(np.int64),
            np.array([p for t in inner for p in t], dtype=np.int64))  # fmt: skip


# Module constants, frozen into the compiled kernels: the sparsity of dF/dy (17 of 36
# entries) spares Hermite-Simpson's Jacobian products and midpoint updates the zeros.
_ROW_START, _ROW_COLS = _row_entries(JACOBIAN_PATTERN)
_PRODUCT_ENTRIES, _PRODUCT_START, _PRODUCT_INNER = _product_terms(JACOBIAN_PATTERN)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def box_system(y, F, J, h, R, A, B, jacobian):  # pragma: no cover - compiled
    """Box scheme on every interval of y, F [nn, 6] (J [nn, 6, 6] = dF/dy; h [nn-1] the
    intervals' lengths, m): R [nn-1, 6] and, if ``jacobian``, A = -I - h/2 J_j and
    B = I - h/2 J_j+1 [nn-1, 6, 6]."""
    for j in range(y.shape[0] - 1):
        half = 0.5 * h[j]
        for i in range(_N):
            R[j, i] = y[j + 1, i] - y[j, i] - half * (F[j, i] + F[j + 1, i])
        if not jacobian:
            continue
        for i in range(_N):
            for k in range(_N):
                A[j, i, k] = -half * J[j, i, k]
                B[j, i, k] = -half * J[j + 1, i, k]
            A[j, i, i] -= 1.0
            B[j, i, i] += 1.0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def box_positions(theta, h, out):  # pragma: no cover - compiled
    """Offsets out [n, 2] (paper frame, m) of the points from the rod tip, from theta [n]
    (rad) and the intervals' lengths h [n-1] (m): X_j+1 = X_j + h_j a1(mean theta), with
    a1 = (sin theta, -cos theta), which keeps every chord exactly h_j long."""
    out[0, 0] = 0.0
    out[0, 1] = 0.0
    for j in range(theta.shape[0] - 1):
        mid = 0.5 * (theta[j] + theta[j + 1])
        out[j + 1, 0] = out[j, 0] + h[j] * np.sin(mid)
        out[j + 1, 1] = out[j, 1] - h[j] * np.cos(mid)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def simpson_positions(theta, h, out):  # pragma: no cover - compiled
    """Offsets out [2 nn - 1, 2] (paper frame, m) of the points from the rod tip, from theta
    [2 nn - 1] (rad) and the intervals' lengths h [nn-1] (m): dX/ds = a1(theta) by
    Simpson's rule node to node, and the cubic Hermite midpoint."""
    out[0, 0] = 0.0
    out[0, 1] = 0.0
    for j in range(0, theta.shape[0] - 1, 2):
        hj = h[j // 2]
        s0, c0 = np.sin(theta[j]), -np.cos(theta[j])
        sm, cm = np.sin(theta[j + 1]), -np.cos(theta[j + 1])
        s1, c1 = np.sin(theta[j + 2]), -np.cos(theta[j + 2])
        out[j + 2, 0] = out[j, 0] + hj / 6.0 * (s0 + 4.0 * sm + s1)
        out[j + 2, 1] = out[j, 1] + hj / 6.0 * (c0 + 4.0 * cm + c1)
        out[j + 1, 0] = 0.5 * (out[j, 0] + out[j + 2, 0]) + hj / 8.0 * (s0 - s1)
        out[j + 1, 1] = 0.5 * (out[j, 1] + out[j + 2, 1]) + hj / 8.0 * (c0 - c1)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def simpson_midpoints(y, F, h):  # pragma: no cover - compiled
    """Odd rows of y [2 nn - 1, 6] from the even ones and their F: the cubic Hermite midpoint
    (h [nn-1] the intervals' lengths, m)."""
    for j in range(0, y.shape[0] - 1, 2):
        eighth = 0.125 * h[j // 2]
        for i in range(_N):
            y[j + 1, i] = 0.5 * (y[j, i] + y[j + 2, i]) + eighth * (F[j, i] - F[j + 2, i])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def simpson_system(y, F, J, h, R, A, B, jacobian):  # pragma: no cover - compiled
    """Hermite-Simpson on every interval of the points y, F [2 nn - 1, 6], midpoints already
    placed by :func:`simpson_midpoints` (J [2 nn - 1, 6, 6] = dF/dy at every point; h [nn-1]
    the intervals' lengths, m): R [nn-1, 6] and, if ``jacobian``, through
    dy_m/dy_j = I/2 + h/8 J_j and
    dy_m/dy_j+1 = I/2 - h/8 J_j+1,
    A = -I - h/6 J_j - h/3 J_m - h^2/12 J_m J_j, B = I - h/6 J_j+1 - h/3 J_m + h^2/12 J_m J_j+1."""
    for j in range(R.shape[0]):
        a, m, b = 2 * j, 2 * j + 1, 2 * j + 2
        hj = h[j]
        for i in range(_N):
            R[j, i] = y[b, i] - y[a, i] - hj / 6.0 * (F[a, i] + 4.0 * F[m, i] + F[b, i])
        if not jacobian:
            continue
        for i in range(_N):
            for k in range(_N):
                A[j, i, k] = -hj / 6.0 * J[a, i, k] - hj / 3.0 * J[m, i, k]
                B[j, i, k] = -hj / 6.0 * J[b, i, k] - hj / 3.0 * J[m, i, k]
        for e in range(_PRODUCT_ENTRIES.shape[0]):  # J_m J_j and J_m J_j+1 where non-zero
            i, k = _PRODUCT_ENTRIES[e, 0], _PRODUCT_ENTRIES[e, 1]
            left, right = 0.0, 0.0
            for q in range(_PRODUCT_START[e], _PRODUCT_START[e + 1]):
                p = _PRODUCT_INNER[q]
                left += J[m, i, p] * J[a, p, k]
                right += J[m, i, p] * J[b, p, k]
            A[j, i, k] -= hj * hj / 12.0 * left
            B[j, i, k] += hj * hj / 12.0 * right
        for i in range(_N):
            A[j, i, i] -= 1.0
            B[j, i, i] += 1.0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def simpson_spread(z, J, h, dy):  # pragma: no cover - compiled
    """The update of all points dy [2 nn - 1, 6] from the nodes' z [nn, 6]: even rows z, odd
    rows the linearised midpoint, (z_j + z_j+1) / 2 + h/8 (J_j z_j - J_j+1 z_j+1) (h [nn-1]
    the intervals' lengths, m)."""
    for j in range(z.shape[0]):
        for i in range(_N):
            dy[2 * j, i] = z[j, i]
    for j in range(z.shape[0] - 1):
        a, b = 2 * j, 2 * j + 2
        eighth = 0.125 * h[j]
        for i in range(_N):
            acc = 0.5 * (z[j, i] + z[j + 1, i])
            for q in range(_ROW_START[i], _ROW_START[i + 1]):  # J's non-zeros only
                k = _ROW_COLS[q]
                acc += eighth * (J[a, i, k] * z[j, k] - J[b, i, k] * z[j + 1, k])
            dy[2 * j + 1, i] = acc


@numba.njit(cache=True, nogil=True, error_model="numpy")
def box_evaluate(y, c, omega, alpha, accel, mu, ej, ejs, rot, k_t, k_n, w, F, J, h, R, A, B,
                 jacobian):  # fmt: skip  # pragma: no cover - compiled
    """F (and J) of :func:`~flycast_ros.core.model.rhs_nodes` at every node, then
    :func:`box_system`: one compiled call per evaluation (the rates and section arrays as
    rhs_nodes takes them)."""
    rhs_nodes(0, 1, y, c, omega, alpha, accel, mu, ej, ejs, rot, k_t, k_n, w, F, J, jacobian)
    box_system(y, F, J, h, R, A, B, jacobian)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def simpson_evaluate(y, c, omega, alpha, accel, mu, ej, ejs, rot, k_t, k_n, w, F, J, h, R, A,
                     B, jacobian):  # fmt: skip  # pragma: no cover - compiled
    """F (and J) at the nodes (even points), the midpoints placed from them
    (:func:`simpson_midpoints`), F (and J) there, then :func:`simpson_system`: one compiled
    call per evaluation (arguments as :func:`box_evaluate`, on all 2 nn - 1 points)."""
    rhs_nodes(0, 2, y, c, omega, alpha, accel, mu, ej, ejs, rot, k_t, k_n, w, F, J, jacobian)
    simpson_midpoints(y, F, h)
    rhs_nodes(1, 2, y, c, omega, alpha, accel, mu, ej, ejs, rot, k_t, k_n, w, F, J, jacobian)
    simpson_system(y, F, J, h, R, A, B, jacobian)


class _Collocation:
    """What both discretisations share: the grid check and the evaluation through their
    compiled ``kernel`` (:func:`box_evaluate`, :func:`simpson_evaluate`)."""

    name: str
    points_per_interval: int
    kernel: staticmethod

    def interval(self, model: LineModel) -> np.ndarray:
        """h [nn-1] (m), the lengths of the intervals between unknown nodes."""
        return model.grid.intervals

    def check(self, model: LineModel) -> None:
        """Raise ValueError unless the model's grid was made for this discretisation."""
        per = model.grid.points_per_interval
        if per != self.points_per_interval:
            raise ValueError(
                f"{self.name} needs a grid of {self.points_per_interval} point(s) per "
                f"interval, this model's has {per} (make_grid points_per_interval)"
            )

    def system(self, model: LineModel, y: np.ndarray, td: TimeDerivatives, F: np.ndarray,
               J: np.ndarray, R: np.ndarray, A: np.ndarray, B: np.ndarray,
               jacobian: bool) -> None:  # fmt: skip
        """R [nn-1, 6] (and if ``jacobian`` A, B [nn-1, 6, 6]) at the points y [n, 6], whose
        midpoints, if any, it places first; F, J [n, 6(, 6)] are filled on the way."""
        self.kernel(y, td.c, td.omega_const, td.alpha_const, td.accel_const,
                    *model.section_arrays, F, J, self.interval(model), R, A, B,
                    jacobian)  # fmt: skip


@dataclass(frozen=True)
class Box(_Collocation):
    """The box scheme (trapezoidal rule between nodes, as the paper's march), second order in ds."""

    name = "box"
    points_per_interval = 1
    kernel = staticmethod(box_evaluate)

    def n_nodes(self, n_points: int) -> int:
        """Unknown nodes among the model's ``n_points``: all of them."""
        return n_points

    def positions(self, theta: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Offsets [n, 2] (paper frame, m) of the points from the rod tip, from the tangent
        angles theta [n] (rad) and the intervals' lengths h [n-1] (m): X_j+1 = X_j + h_j
        a1(mean theta), which keeps every chord exactly h_j long."""
        out = np.empty((theta.shape[0], 2))
        box_positions(np.ascontiguousarray(theta), np.ascontiguousarray(h), out)  # one signature
        return out


@dataclass(frozen=True)
class HermiteSimpson(_Collocation):
    """Hermite-Simpson (Lobatto IIIA) collocation, fourth order in ds; one midpoint per interval."""

    name = "hermite_simpson"
    points_per_interval = 2
    kernel = staticmethod(simpson_evaluate)

    def n_nodes(self, n_points: int) -> int:
        """Unknown nodes among the model's ``n_points`` (odd): the even points."""
        if n_points % 2 == 0:
            raise ValueError(f"Hermite-Simpson needs an odd number of points, got {n_points}")
        return (n_points + 1) // 2

    def positions(self, theta: np.ndarray, h: np.ndarray) -> np.ndarray:
        """Offsets [2 nn - 1, 2] (paper frame, m) of the points from the rod tip, from the
        tangent angles theta [2 nn - 1] (rad) and the intervals' lengths h [nn-1] (m), to the
        scheme's order: dX/ds = a1(theta) by Simpson's rule node to node and the cubic Hermite
        midpoint."""
        out = np.empty((theta.shape[0], 2))
        simpson_positions(np.ascontiguousarray(theta), np.ascontiguousarray(h), out)
        return out


Discretisation = Box | HermiteSimpson


DISCRETISATIONS: dict[str, Discretisation] = {"box": Box(), "hermite_simpson": HermiteSimpson()}
