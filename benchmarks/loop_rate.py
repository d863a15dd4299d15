"""How fast the line's material turns as the loop rolls through it (issue 5, target 1: what
sets the time step).

    .venv/bin/python benchmarks/loop_rate.py [--out FILE]

Method
------
One well-resolved run of the benchmark cast (msg_configs/benchmark.yaml) at :data:`SETTINGS`
(0.4 cm from the converged reference up to 0.94 s, benchmarks/results/accuracy_cost.md),
up to :data:`T_END`. After every step the script takes the largest angular velocity
|theta_t| (rad/s) over the line, where it is (arc length s from the rod tip) and the largest
curvature |kappa| (1/m). Per 50 ms window it prints their maxima and the angle a material
point then turns in one step, |theta_t| dt, for a few step sizes: a time scheme of order p
makes an error of order (|theta_t| dt)^(p+1) per step in the turn, so that angle says which
dt can follow the loop at all, whatever the cost of a step.

The loop's speed along the line is |theta_t| / |kappa| (m/s): how fast the bend travels
through the material.
"""

from __future__ import annotations

import argparse

import _common
import numpy as np

from flycast_ros.config.scenario import build_simulator, load_scenario

SETTINGS = {
    "solver.ds": 0.02,
    "solver.discretisation": "hermite_simpson",
    "solver.time_scheme": "bdf2",
    "schedule.type": "fixed",
    "schedule.dt": 1e-4,
}
T_END = 0.95  # s: where the reference is converged
WINDOW = 0.05  # s
STEPS = (2e-4, 4e-4, 2e-3)  # s: BDF2's and generalised-alpha's steps within 2 cm; 3x real time
KAPPA = 3


def trace() -> np.ndarray:
    """Per step: t (s), max |theta_t| (rad/s), its s (m), max |kappa| (1/m); [n_steps, 4]."""
    scenario = load_scenario(_common.BENCHMARK, SETTINGS)
    sim = build_simulator(scenario)
    s = sim.model.grid.s
    rows = []
    while sim.time < T_END - 1e-9:
        sim.step(scenario.rod_tip, T_END)
        rate = np.abs(sim.history.theta_t)
        j = int(np.argmax(rate))
        rows.append((sim.time, rate[j], s[j], np.max(np.abs(sim.y[:, KAPPA]))))
    return np.array(rows)


def table(rows: np.ndarray) -> list[str]:
    """The per-window maxima as markdown rows."""
    head = " | ".join(f"turn a step at dt {1e3 * dt:g} ms (rad)" for dt in STEPS)
    lines = [f"| window (s) | max angular velocity (rad/s) | at s (m) | max curvature (1/m) | "
             f"loop speed, rate / curvature (m/s) | {head} |",
             "|---" * (5 + len(STEPS)) + "|"]  # fmt: skip
    for t0 in np.arange(0.0, T_END - 1e-9, WINDOW):
        inside = (rows[:, 0] > t0) & (rows[:, 0] <= t0 + WINDOW + 1e-12)
        if not inside.any():
            continue
        w = rows[inside]
        k = int(np.argmax(w[:, 1]))
        rate, where, kappa = w[k, 1], w[k, 2], np.max(w[:, 3])
        turns = " | ".join(f"{rate * dt:.3f}" for dt in STEPS)
        lines.append(f"| {t0:.2f}-{t0 + WINDOW:.2f} | {rate:.1f} | {where:.2f} | {kappa:.1f} | "
                     f"{rate / kappa:.1f} | {turns} |")  # fmt: skip
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="loop_rate.md")
    args = parser.parse_args()
    rows = trace()
    settings = ", ".join(f"{k} {v}" for k, v in SETTINGS.items())
    lines = [f"{_common.machine()}.", "", f"Benchmark cast at {settings}, to {T_END} s.", ""]
    lines += table(rows)
    text = "\n".join(lines) + "\n"
    print(text)
    _common.write(args.out, "How fast the loop turns the line (issue 5, target 1)", text)


if __name__ == "__main__":
    main()
