"""How the benchmark cast amplifies a small perturbation, before and after the line goes into
compression at the end of the turnover (issue 5, target 1: why nothing converges after 0.95 s).

    .venv/bin/python benchmarks/sensitivity.py [--quick] [--out FILE]

Method
------
Each setting of :data:`SETTINGS` is run twice on the benchmark cast (msg_configs/benchmark.yaml):
as given, and with the fly's mass larger by the relative amount :data:`EPSILON`. Same solver,
same fixed time steps, so the two runs differ only by the perturbation. At every output
time (10 ms) the script prints the largest distance between the two lines (same grid, point
by point) and, for the unperturbed run, the smallest tension along the line. A negative
tension is compression; a compressed elastica buckles at a rate up to
``sigma = |T| / (2 sqrt(EJ mu))`` (wavenumber ``k^2 = |T| / (2 EJ)``), which the script
prints with the line's thinnest EJ and mu. The growth rate of the separation over a window,
``ln(d(t2) / d(t1)) / (t2 - t1)``, is printed per 50 ms window.

A second-order discretisation error of size e at time t1 is such a perturbation: it leaves
the cast e * d(t2) / d(t1) off at t2 (while it stays small). The amplification from 0.95 s
to the end of the cast is what sets how accurate a run must be at 0.95 s to be within 2 cm
at 1.13 s.
"""

from __future__ import annotations

import argparse

import _common
import numpy as np

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.cast import run_cast

EPSILON = 1e-8  # relative change of the fly's mass
SETTINGS = (
    {"solver.ds": 0.01, "solver.time_scheme": "bdf2", "schedule.type": "fixed",
     "schedule.dt": 2e-4},
    {"solver.ds": 0.0033, "solver.time_scheme": "bdf2", "schedule.type": "fixed",
     "schedule.dt": 2e-4},
)  # fmt: skip
QUICK = SETTINGS[:1]
WINDOWS = (0.6, 0.7, 0.8, 0.9, 0.95, 1.0, 1.05, 1.1, 1.13)


def cast(settings: dict, relative_mass: float):
    """Arrays of the benchmark cast at ``settings`` with the fly's mass scaled, and the model."""
    base = load_scenario(_common.BENCHMARK, settings)
    scenario = load_scenario(
        _common.BENCHMARK, {**settings, "fly.mass": base.get("fly.mass") * relative_mass}
    )
    sim = build_simulator(scenario)
    result = run_cast(sim, scenario.rod_tip, scenario.get("duration"),
                      scenario.get("output.interval"))  # fmt: skip
    return result.arrays(), sim.model


def separation(a: dict, b: dict) -> np.ndarray:
    """Largest distance (m) between the two runs' lines at every output time [nt]."""
    return np.max(np.hypot(a["x"] - b["x"], a["z"] - b["z"]), axis=1)


def table(settings: dict) -> list[str]:
    """The markdown rows of one setting."""
    base, model = cast(settings, 1.0)
    pert, _ = cast(settings, 1.0 + EPSILON)
    d = separation(base, pert)
    t = base["t"]
    ej = float(np.min(model.grid.bending_stiffness))
    mu = float(np.min(model.grid.mass_per_length))
    t_min = np.min(base["tension"], axis=1)
    lines = [f"### ds {settings['solver.ds']} m, BDF2, fixed dt {settings['schedule.dt']} s "
             f"({model.n_nodes} nodes)", "",
             "| window (s) | separation at start (m) | at end (m) | growth rate (1/s) | "
             "least tension in window (N) | buckling rate sigma of that tension (1/s) |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for t1, t2 in zip(WINDOWS[:-1], WINDOWS[1:], strict=True):
        i, k = int(np.argmin(np.abs(t - t1))), int(np.argmin(np.abs(t - t2)))
        rate = np.log(d[k] / d[i]) / (t[k] - t[i]) if d[i] > 0 and d[k] > 0 else np.nan
        least = float(np.min(t_min[i : k + 1]))
        sigma = -least / (2.0 * np.sqrt(ej * mu)) if least < 0 else 0.0
        lines.append(f"| {t1:.2f}-{t2:.2f} | {d[i]:.2e} | {d[k]:.2e} | {rate:.0f} | "
                     f"{least:+.3f} | {sigma:.0f} |")  # fmt: skip
    late = (t_min < 0.0) & (t > 0.7)
    onset = t[np.argmax(late)] if np.any(late) else np.nan
    i95, iend = int(np.argmin(np.abs(t - 0.95))), t.size - 1
    lines += ["", f"First output time after 0.7 s with compression somewhere on the line: "
              f"{onset:.2f} s. Amplification of the separation from 0.95 s to "
              f"{t[iend]:.2f} s: {d[iend] / d[i95]:.0f}x. EJ {ej:.2e} N m^2, mu {mu:.2e} kg/m "
              "(the thinnest part of the line).", ""]  # fmt: skip
    print("\n".join(lines))
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the coarse setting only")
    parser.add_argument("--out", default="sensitivity.md")
    args = parser.parse_args()
    lines = [f"{_common.machine()}.", "",
             f"Two runs per setting, the second with the fly's mass larger by {EPSILON:g} "
             "(relative); separation = the largest distance between their lines.", ""]  # fmt: skip
    for settings in QUICK if args.quick else SETTINGS:
        lines += table(settings)
    _common.write(args.out, "Sensitivity of the benchmark cast to a small perturbation",
                  "\n".join(lines) + "\n")  # fmt: skip


if __name__ == "__main__":
    main()
