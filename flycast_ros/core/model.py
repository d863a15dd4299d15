"""The continuum model of the fly line: equations (21)-(31) and boundary conditions (36)-(41).

Unknowns per node, eq. (45): ``y = [v1, v2, theta, kappa, f1, f2]`` — local velocity
components (m/s), tangent angle (rad), curvature (1/m), tension and shear (N). The paper
frame is used throughout: e1 vertical pointing down, e2 horizontal; the unit tangent is
``a1 = sin(theta) e1 - cos(theta) e2`` and the normal ``a2 = cos(theta) e1 + sin(theta) e2``
(eq. 1). Time rates come in through :class:`~flycast_ros.core.time_scheme.TimeDerivatives`,
so this module is independent of the time discretisation and of the solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flycast_ros.core.line import Environment, Fly, LineGrid, LineMaterial
from flycast_ros.core.time_scheme import TimeDerivatives

V1, V2, THETA, KAPPA, F1, F2 = range(6)
N_UNKNOWNS = 6
# (row, column) of the entries of dF/dy that can be non-zero (LineModel.rhs).
JACOBIAN_PATTERN = (
    (V1, V2), (V1, KAPPA), (V2, V1), (V2, THETA), (V2, KAPPA), (THETA, KAPPA),
    (KAPPA, THETA), (KAPPA, KAPPA), (KAPPA, F2), (F1, V1), (F1, THETA), (F1, KAPPA),
    (F1, F2), (F2, V2), (F2, THETA), (F2, KAPPA), (F2, F1),
)  # fmt: skip


def rotation(theta: np.ndarray) -> np.ndarray:
    """L(theta) of eq. (1), shape [..., 2, 2]: local components = L @ inertial components."""
    s, c = np.sin(theta), np.cos(theta)
    return np.stack((np.stack((s, -c), -1), np.stack((c, s), -1)), -2)


def to_local(theta: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Local components [..., 2] of inertial vectors ``vec`` [..., 2] at angles ``theta`` [...]."""
    s, c = np.sin(theta), np.cos(theta)
    return np.stack((s * vec[..., 0] - c * vec[..., 1], c * vec[..., 0] + s * vec[..., 1]), -1)


def to_inertial(theta: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Inertial components [..., 2] of local vectors ``vec`` [..., 2]: L^T vec (eq. 48)."""
    s, c = np.sin(theta), np.cos(theta)
    return np.stack((s * vec[..., 0] + c * vec[..., 1], -c * vec[..., 0] + s * vec[..., 1]), -1)


@dataclass(frozen=True)
class LineModel:
    """Right-hand side, Jacobian and end conditions of the two-point problem of one time step."""

    grid: LineGrid
    material: LineMaterial
    environment: Environment
    fly: Fly

    def __post_init__(self) -> None:
        g = self.grid
        rho_air = self.environment.rho_air_drag
        # Morison drag (28, 29): h1 = -k_t v1|v1|, h2 = -k_n v2|v2|  (kg/m^2)
        object.__setattr__(
            self, "_k_t", 0.5 * rho_air * np.pi * g.diameter * self.material.drag_tangential
        )
        object.__setattr__(self, "_k_n", 0.5 * rho_air * g.diameter * self.material.drag_normal)
        object.__setattr__(self, "_weight", g.mass_per_length * self.environment.g_effective)
        object.__setattr__(self, "_gamma_fly", self.fly.gamma(rho_air))
        # Constant Jacobian entries of (24), computed once.
        ej = g.bending_stiffness
        object.__setattr__(self, "_minus_inv_ej", -1.0 / ej)
        object.__setattr__(self, "_minus_ejs_over_ej", -g.bending_stiffness_ds / ej)

    @property
    def n_nodes(self) -> int:
        """Number of nodes nn."""
        return self.grid.s.shape[0]

    def rhs(self, y: np.ndarray, td: TimeDerivatives, jacobian: bool = True):
        """dy/ds = F(y) of eqs. (21)-(26) at every node, and its Jacobian dF/dy.

        y: [nn, 6]. Returns F [nn, 6] and, if ``jacobian``, J [nn, 6, 6] with
        ``J[j, i, k] = dF_i / dy_k`` at node j. Both are new arrays on every call.
        """
        F = np.empty_like(y)
        if not jacobian:
            self.rhs_into(y, td, F)
            return F
        J = np.zeros(y.shape + (N_UNKNOWNS,))
        self.rhs_into(y, td, F, J)
        return F, J

    def rhs_into(
        self, y: np.ndarray, td: TimeDerivatives, F: np.ndarray, J: np.ndarray | None = None
    ) -> None:
        """:meth:`rhs` written into caller-owned buffers: F [nn, 6] and, if given, J [nn, 6, 6].

        Only the structurally non-zero entries of J are written (17 per node, listed in
        :data:`JACOBIAN_PATTERN`); the caller keeps the others at zero, so a buffer zeroed once
        can be reused from call to call. The arithmetic is that of the equations below,
        operation for operation, so the results do not depend on which entry point is used.
        """
        g = self.grid
        v1, v2, theta, kappa, f1, f2 = y.T
        sin, cos = np.sin(theta), np.cos(theta)
        c = td.c
        # Local components of the history part of the inertial acceleration, L @ accel_const.
        q1, q2 = td.accel_const[:, 0], td.accel_const[:, 1]
        p1 = sin * q1
        p1 -= cos * q2
        p2 = cos * q1
        p2 += sin * q2
        mu, ej = g.mass_per_length, g.bending_stiffness
        w = self._weight
        abs1, abs2 = np.abs(v1), np.abs(v2)
        np.multiply(kappa, v2, out=F[:, V1])  # (21)
        np.multiply(-kappa, v1, out=F[:, V2])  # (22): -kappa v1 + theta_t
        F[:, V2] += c * theta + td.omega_const
        F[:, THETA] = kappa  # (23)
        # (24): (-f2 - EJ' kappa + I theta_tt) / EJ, theta_tt = c^2 theta + alpha_const
        tmp = -f2 - g.bending_stiffness_ds * kappa
        tmp += g.rotary_inertia * (c * c * theta + td.alpha_const)
        np.divide(tmp, ej, out=F[:, KAPPA])
        # (25), (26) with F1 = h1 + rho g A sin(theta), F2 = h2 + rho g A cos(theta) (28-31);
        # mu acc1 = mu (c v1 + p1) = dv1/dt - th_t v2, mu acc2 likewise (49)
        out = F[:, F1]
        np.multiply(kappa, f2, out=out)
        out += self._k_t * v1 * abs1
        out -= w * sin
        out += mu * (c * v1 + p1)
        out = F[:, F2]
        np.multiply(-kappa, f1, out=out)
        out += self._k_n * v2 * abs2
        out -= w * cos
        out += mu * (c * v2 + p2)
        if J is None:
            return
        J[:, V1, V2] = kappa
        J[:, V1, KAPPA] = v2
        np.negative(kappa, out=J[:, V2, V1])
        J[:, V2, THETA] = c
        np.negative(v1, out=J[:, V2, KAPPA])
        J[:, THETA, KAPPA] = 1.0
        np.divide(g.rotary_inertia * c * c, ej, out=J[:, KAPPA, THETA])
        J[:, KAPPA, KAPPA] = self._minus_ejs_over_ej
        J[:, KAPPA, F2] = self._minus_inv_ej
        out = J[:, F1, V1]
        np.multiply(2 * self._k_t, abs1, out=out)
        out += mu * c
        out = J[:, F1, THETA]
        np.multiply(-w, cos, out=out)
        out += mu * p2
        J[:, F1, KAPPA] = f2
        J[:, F1, F2] = kappa
        out = J[:, F2, V2]
        np.multiply(2 * self._k_n, abs2, out=out)
        out += mu * c
        out = J[:, F2, THETA]
        np.multiply(w, sin, out=out)
        out -= mu * p1
        np.negative(f1, out=J[:, F2, KAPPA])
        np.negative(kappa, out=J[:, F2, F1])

    def rod_tip_condition(self, y0: np.ndarray, tip_velocity: np.ndarray):
        """Residual [3] and Jacobian [3, 6] of the hinged rod tip, eqs. (36)-(38).

        ``tip_velocity`` [2] is the rod tip's inertial velocity (paper frame); its local
        components g = L(theta(0)) V depend on the unknown theta(0).
        """
        g1, g2 = to_local(y0[THETA], tip_velocity)
        r = np.array([y0[V1] - g1, y0[V2] - g2, y0[KAPPA]])
        C = np.zeros((3, N_UNKNOWNS))
        C[0, V1], C[0, THETA] = 1.0, -g2  # d g1/d theta = g2
        C[1, V2], C[1, THETA] = 1.0, g1  # d g2/d theta = -g1
        C[2, KAPPA] = 1.0
        return r, C

    def fly_condition(self, yl: np.ndarray, td: TimeDerivatives):
        """Residual [3] and Jacobian [3, 6] of the fly at s = l, eqs. (39)-(41).

        Without a fly (mass and drag zero) they reduce to a free end, f1 = f2 = kappa = 0.
        """
        m, gam, grav = self.fly.mass, self._gamma_fly, self.environment.g_effective
        v1, v2, theta = yl[V1], yl[V2], yl[THETA]
        sin, cos = np.sin(theta), np.cos(theta)
        q1, q2 = td.accel_const[-1]
        p1, p2 = sin * q1 - cos * q2, cos * q1 + sin * q2
        speed = np.hypot(v1, v2)
        r = np.array(
            [
                m * (td.c * v1 + p1) - m * grav * sin + gam * speed * v1 + yl[F1],  # (39)
                m * (td.c * v2 + p2) - m * grav * cos + gam * speed * v2 + yl[F2],  # (40)
                yl[KAPPA],  # (41)
            ]
        )
        inv = 1.0 / speed if speed > 0 else 0.0
        C = np.zeros((3, N_UNKNOWNS))
        C[0, V1] = m * td.c + gam * (speed + v1 * v1 * inv)
        C[0, V2] = gam * v1 * v2 * inv
        C[0, THETA] = m * p2 - m * grav * cos
        C[0, F1] = 1.0
        C[1, V1] = gam * v1 * v2 * inv
        C[1, V2] = m * td.c + gam * (speed + v2 * v2 * inv)
        C[1, THETA] = -m * p1 + m * grav * sin
        C[1, F2] = 1.0
        C[2, KAPPA] = 1.0
        return r, C
