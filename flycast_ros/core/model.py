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

    @property
    def n_nodes(self) -> int:
        """Number of nodes nn."""
        return self.grid.s.shape[0]

    def rhs(self, y: np.ndarray, td: TimeDerivatives, jacobian: bool = True):
        """dy/ds = F(y) of eqs. (21)-(26) at every node, and its Jacobian dF/dy.

        y: [nn, 6]. Returns F [nn, 6] and, if ``jacobian``, J [nn, 6, 6] with
        ``J[j, i, k] = dF_i / dy_k`` at node j.
        """
        g = self.grid
        v1, v2, theta, kappa, f1, f2 = y.T
        sin, cos = np.sin(theta), np.cos(theta)
        c = td.c
        omega = c * theta + td.omega_const  # theta_t
        alpha = c * c * theta + td.alpha_const  # theta_tt
        # Local components of the history part of the inertial acceleration, L @ accel_const.
        q1, q2 = td.accel_const[:, 0], td.accel_const[:, 1]
        p1, p2 = sin * q1 - cos * q2, cos * q1 + sin * q2
        acc1, acc2 = c * v1 + p1, c * v2 + p2  # = dv1/dt - th_t v2, dv2/dt + th_t v1 (49)
        mu, ej = g.mass_per_length, g.bending_stiffness
        w = self._weight
        F = np.empty_like(y)
        F[:, V1] = kappa * v2  # (21)
        F[:, V2] = -kappa * v1 + omega  # (22)
        F[:, THETA] = kappa  # (23)
        F[:, KAPPA] = (-f2 - g.bending_stiffness_ds * kappa + g.rotary_inertia * alpha) / ej  # (24)
        # (25), (26) with F1 = h1 + rho g A sin(theta), F2 = h2 + rho g A cos(theta) (28-31)
        F[:, F1] = kappa * f2 + self._k_t * v1 * np.abs(v1) - w * sin + mu * acc1
        F[:, F2] = -kappa * f1 + self._k_n * v2 * np.abs(v2) - w * cos + mu * acc2
        if not jacobian:
            return F
        J = np.zeros(y.shape + (N_UNKNOWNS,))
        J[:, V1, V2] = kappa
        J[:, V1, KAPPA] = v2
        J[:, V2, V1] = -kappa
        J[:, V2, THETA] = c
        J[:, V2, KAPPA] = -v1
        J[:, THETA, KAPPA] = 1.0
        J[:, KAPPA, THETA] = g.rotary_inertia * c * c / ej
        J[:, KAPPA, KAPPA] = -g.bending_stiffness_ds / ej
        J[:, KAPPA, F2] = -1.0 / ej
        J[:, F1, V1] = 2 * self._k_t * np.abs(v1) + mu * c
        J[:, F1, THETA] = -w * cos + mu * p2
        J[:, F1, KAPPA] = f2
        J[:, F1, F2] = kappa
        J[:, F2, V2] = 2 * self._k_n * np.abs(v2) + mu * c
        J[:, F2, THETA] = w * sin - mu * p1
        J[:, F2, KAPPA] = -f1
        J[:, F2, F1] = -kappa
        return F, J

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
