"""A time scheme of higher order, probed: ESDIRK steps of the benchmark cast (issue 5, target 1).

    .venv/bin/python benchmarks/esdirk_probe.py [--ds 0.02] [--dt 0.001 0.00125 0.002 0.0025]

Why
---
Target 1 needs steps much longer than the 0.4 ms on which generalised-alpha is within 2 cm
(accuracy_cost.md, loop_rate.md). The usual way to longer steps at the same error on a
stiff problem is an L-stable scheme of higher order. This probe steps the cast with two
stiffly accurate, L-stable ESDIRK schemes of Kennedy & Carpenter (Appl. Numer. Math. 44,
2003; the implicit tableaus of ARK3(2)4L[2]SA and ARK4(3)6L[2]SA, as SUNDIALS' ARKODE ships
them), and counts what a step costs. It is a probe, not a scheme of the package: fixed
steps only, no error estimate, no live use.

Method
------
- Each implicit stage i is one two-point problem of the form a generalised-alpha step
  solves: with c = 1 / (a_ii dt), ``theta_i = theta_n + dt sum_j a_ij omega_j`` gives
  ``omega_i = c theta_i + omega_const`` (the stages before it known), and likewise
  omega -> theta_tt and inertial velocity -> acceleration: the three quantities that the
  package's schemes discretise, carried to the model as
  :class:`~flycast_ros.core.time_scheme.TimeDerivatives`. The package's block solver
  (Hermite-Simpson in s) solves it, from a guess: the quadratic through the nearest three
  of y_n-1, y_n and the stages solved, theta from its stage relation with omega so
  extrapolated.
- The rod tip's velocity is the motion's at t_n + c_i dt, its position advanced with the
  tableau's weights. The first step from rest is the simulator's (backward Euler).
- The steps divide the 10 ms between frames (a step that did not would be shortened at
  each frame, and the mean step would not be the one named). Errors against the accuracy_cost
  reference (out/accuracy_cost/, made by accuracy_cost.py), as that script defines them,
  to 0.94 s (the span where the reference is converged). The package's default
  (generalised-alpha 0.5, 0.4 ms) runs alongside, through :func:`run_cast`.
- Wall times are of this process on one core and drift with the machine; the iteration
  and factorisation counts do not.

Prints the table and writes benchmarks/results/esdirk_probe.md.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import _common
import accuracy_cost as ac
import numpy as np

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.cast import run_cast
from flycast_ros.core.model import F1, THETA, inertial_velocity
from flycast_ros.core.simulation import paper_to_rep, rep_to_paper
from flycast_ros.core.time_scheme import History, TimeDerivatives

END = 0.95  # s: the span where the reference is converged (accuracy_cost.CONVERGED_UNTIL)
FRAME = 0.01  # s
_G3 = 1767732205903 / 4055673282236
ESDIRK3 = np.array([
    [0.0, 0.0, 0.0, 0.0],
    [_G3, _G3, 0.0, 0.0],
    [2746238789719 / 10658868560708, -640167445237 / 6845629431997, _G3, 0.0],
    [1471266399579 / 7840856788654, -4482444167858 / 7529755066697,
     11266239266428 / 11593286722821, _G3],
])  # fmt: skip
"""ARK3(2)4L[2]SA, implicit part: third order, stage order 2, a_ii = 0.4359."""
ESDIRK4 = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 4, 1 / 4, 0.0, 0.0, 0.0, 0.0],
    [8611 / 62500, -1743 / 31250, 1 / 4, 0.0, 0.0, 0.0],
    [5012029 / 34652500, -654441 / 2922500, 174375 / 388108, 1 / 4, 0.0, 0.0],
    [15267082809 / 155376265600, -71443401 / 120774400, 730878875 / 902184768,
     2285395 / 8070912, 1 / 4, 0.0],
    [82889 / 524892, 0.0, 15625 / 83664, 69875 / 102672, -2260 / 8211, 1 / 4],
])  # fmt: skip
"""ARK4(3)6L[2]SA, implicit part: fourth order, stage order 2, a_ii = 1/4."""
TABLEAUS = {"esdirk3": ESDIRK3, "esdirk4": ESDIRK4}


def order_defects(a: np.ndarray) -> list[float]:
    """The residuals of the order conditions up to order 4 of a stiffly accurate tableau
    ``a`` [s, s] (weights its last row): a check that the coefficients were copied right."""
    b, c = a[-1], a.sum(axis=1)
    return [b.sum() - 1, b @ c - 1 / 2, b @ c**2 - 1 / 3, b @ (a @ c) - 1 / 6,
            b @ c**3 - 1 / 4, b @ (c * (a @ c)) - 1 / 8, b @ (a @ c**2) - 1 / 12,
            b @ (a @ (a @ c)) - 1 / 24]  # fmt: skip


def _nearest_quadratic(times: list[float], values: list[np.ndarray], t: float) -> np.ndarray:
    """The Lagrange polynomial through the (up to) three ``times`` nearest ``t``, at ``t``."""
    near = sorted(range(len(times)), key=lambda k: abs(times[k] - t))[:3]
    out = np.zeros_like(values[0])
    for a in near:
        w = np.prod([(t - times[b]) / (times[a] - times[b]) for b in near if b != a])
        out = out + w * values[a]
    return out


@dataclass
class _State:
    """The probe's line: time (s), the scheme's history, y [nn, 6], the level before it,
    the rod tip's position [2] (paper frame)."""

    t: float
    history: History
    y: np.ndarray
    y_before: np.ndarray
    dt_before: float
    tip_position: np.ndarray


class Counts:
    """Solves, Newton iterations and factorisations taken."""

    def __init__(self) -> None:
        self.solves = self.iterations = self.factorizations = 0


def esdirk_step(sim, rod_tip, st: _State, dt: float, a: np.ndarray, counts: Counts) -> None:
    """One ESDIRK step of ``dt`` s of the probe's state ``st`` with the tableau ``a``."""
    h, stages = st.history, a.shape[0]
    c_nodes, c = a.sum(axis=1), 1.0 / (a[1, 1] * dt)
    omega, alpha, acceleration = [h.theta_t], [h.theta_tt], [h.acceleration]
    tip = [rep_to_paper(np.asarray(rod_tip.velocity(st.t), dtype=float))]
    times, values = [-st.dt_before, 0.0], [st.y_before, st.y]
    for i in range(1, stages):
        prior = range(i)
        known_theta = h.theta + dt * sum(a[i, j] * omega[j] for j in prior)
        known_omega = h.theta_t + dt * sum(a[i, j] * alpha[j] for j in prior)
        known_velocity = h.velocity + dt * sum(a[i, j] * acceleration[j] for j in prior)
        omega_const = -c * known_theta
        td = TimeDerivatives(c, omega_const, c * (omega_const - known_omega), -c * known_velocity)
        t_i = c_nodes[i] * dt
        tip.append(rep_to_paper(np.asarray(rod_tip.velocity(st.t + t_i), dtype=float)))
        guess = _nearest_quadratic(times, values, t_i)
        omega_guess = _nearest_quadratic([0.0] + [c_nodes[j] * dt for j in range(1, i)],
                                         omega, t_i)  # fmt: skip
        guess[:, THETA] = known_theta + a[i, i] * dt * omega_guess
        result = sim.solver.solve(sim.model, td, tip[-1], guess)
        if not result.converged:
            raise RuntimeError(f"stage {i} not solved at t = {st.t:.4f} s")
        counts.solves += 1
        counts.iterations += result.iterations
        counts.factorizations += result.factorizations
        y = result.y
        vel = np.empty((y.shape[0], 2))
        inertial_velocity(y, vel)
        omega.append(c * y[:, THETA] + td.omega_const)
        alpha.append(c * c * y[:, THETA] + td.alpha_const)
        acceleration.append(c * vel + td.accel_const)
        times.append(t_i)
        values.append(y)
    # stiffly accurate: the last stage is the step's end
    st.tip_position = st.tip_position + dt * sum(a[-1, i] * tip[i] for i in range(stages))
    st.history = History(y[:, THETA].copy(), omega[-1], alpha[-1], vel, acceleration[-1], dt)
    st.y_before, st.dt_before, st.y, st.t = st.y, dt, y, st.t + dt


def probe(scenario, a: np.ndarray, dt: float,
          wrap: Callable[[Any], Any] | None = None) -> tuple[dict, float, Counts, int]:  # fmt: skip
    """The cast to END on steps of ``dt`` with tableau ``a``: accuracy_cost's arrays, wall
    time (s), counts, steps. ``wrap``, if given, replaces the simulator's solver by
    ``wrap(solver)`` for the ESDIRK steps (newton_work.py's capped Newton loop)."""
    sim = build_simulator(scenario)
    rod_tip, disc, h = scenario.rod_tip, sim.solver.discretisation, sim.model.grid.intervals
    rest_tension = sim.y[None, :, F1].copy()  # the frame at t = 0, as run_cast's first
    wall0 = time.perf_counter()
    sim.step(rod_tip, t_max=dt)  # from rest, as the simulator starts (backward Euler)
    # no level before the first: the first guess is the first level itself
    st = _State(sim.time, sim.history, sim.y.copy(), sim.y.copy(), dt, sim.tip_position.copy())
    if wrap is not None:
        sim.solver = wrap(sim.solver)
    counts, steps = Counts(), 1
    frames_t, xz, step_t, step_tension = [], [], [st.t], [st.y[0, F1]]
    for frame in np.arange(1, int(round(END / FRAME)) + 1) * FRAME:
        while st.t < frame - 1e-12:
            esdirk_step(sim, rod_tip, st, min(dt, frame - st.t), a, counts)
            steps += 1
            step_t.append(st.t)
            step_tension.append(st.y[0, F1])
        pos = paper_to_rep(st.tip_position + disc.positions(st.y[:, THETA], h))
        frames_t.append(st.t)
        xz.append(pos)
    wall = time.perf_counter() - wall0
    xz = np.array(xz)
    data = {"t": np.array(frames_t), "s": sim.model.grid.s, "x": xz[..., 0], "z": xz[..., 1],
            "step_t": np.array(step_t), "step_tip_tension": np.array(step_tension),
            "tension": rest_tension}  # fmt: skip
    return data, wall, counts, steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ds", type=float, default=0.02)
    parser.add_argument("--dt", type=float, nargs="+", default=[0.001, 0.00125, 0.002, 0.0025])
    parser.add_argument("--out", default="esdirk_probe.md")
    args = parser.parse_args()
    for name, a in TABLEAUS.items():
        print(f"{name}: order-condition residuals", " ".join(f"{d:.1e}" for d in order_defects(a)))
    ref = ac.run(ac.REFERENCE_LADDER[-1])
    base = {"solver.ds": args.ds, "solver.discretisation": "hermite_simpson",
            "schedule.type": "fixed"}  # fmt: skip
    ac.run({"solver.ds": 0.5, "duration": 0.01}, fresh=True)  # compile the kernels first
    lines = [
        f"{_common.machine()}. Benchmark cast to {END} s, Hermite-Simpson at ds {args.ds} m, "
        "block solver, Newton tolerance 1e-4; errors against accuracy_cost.md's reference "
        "(position: the largest distance at the Figure 7 times to 0.94 s; tension: RMS of the "
        "rod-tip tension to 0.95 s, % of the reference's peak).",
        "",
        "| scheme | dt (ms) | steps | solves a step | Newton iterations a step (a solve) "
        "| factorisations a step | iterations per simulated ms | position error (cm) "
        "| tension error (%) | wall (s) | real-time factor |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    scenario = load_scenario(_common.BENCHMARK, {**base, **_common.generalized_alpha(0.5),
                                                 "schedule.dt": 4e-4, "duration": END})  # fmt: skip
    res = run_cast(build_simulator(scenario), scenario.rod_tip, END, FRAME)
    data = res.arrays()
    its, n = int(res.step_iterations.sum()), res.step_t.size
    lines.append(
        f"| generalised-alpha 0.5 (the default) | 0.4 | {n} | 1 | {its / n:.2f} | "
        f"{res.step_factorizations.sum() / n:.2f} | {its / (1e3 * END):.1f} | "
        f"{100 * ac.position_error(data, ref, 0.94):.2f} | "
        f"{100 * ac.tension_error(data, ref, END):.3f} | {res.wall_time:.2f} | "
        f"{END / res.wall_time:.2f} |"
    )
    print(lines[-1], flush=True)
    for name, a in TABLEAUS.items():
        for dt in args.dt:
            # the simulator takes only the first step (backward Euler for every scheme)
            scenario = load_scenario(_common.BENCHMARK, {**base, "schedule.dt": dt,
                                                         "solver.time_scheme": "bdf2"})  # fmt: skip
            try:
                data, wall, counts, steps = probe(scenario, a, dt)
            except RuntimeError as exc:
                lines.append(f"| {name} | {1e3 * dt:g} | failed: {exc} |" + " |" * 8)
                continue
            esdirk_steps = steps - 1
            lines.append(
                f"| {name} | {1e3 * dt:g} | {steps} | {a.shape[0] - 1} | "
                f"{counts.iterations / esdirk_steps:.2f} "
                f"({counts.iterations / counts.solves:.2f}) | "
                f"{counts.factorizations / esdirk_steps:.2f} | "
                f"{counts.iterations / (1e3 * END):.1f} | "
                f"{100 * ac.position_error(data, ref, 0.94):.2f} | "
                f"{100 * ac.tension_error(data, ref, END):.3f} | {wall:.2f} | {END / wall:.2f} |"
            )
            print(lines[-1], flush=True)
    table = "\n".join(lines) + "\n"
    print(table)
    _common.write(args.out, "A time scheme of higher order, probed: ESDIRK on the benchmark cast",
                  table)  # fmt: skip


if __name__ == "__main__":
    main()
