"""How the benchmark cast amplifies a small perturbation: of the line's shape near the rod tip
during the stroke and the stop (issue 5, target 1: why a run must be so accurate at the
stop), and of the fly's mass through the end of the turnover (why nothing converges after
0.95 s).

    .venv/bin/python benchmarks/sensitivity.py [--quick] [--out FILE]

Method
------
Near the rod tip (:data:`TIP_SETTINGS`): the benchmark cast (msg_configs/benchmark.yaml) is
run to each time of :data:`TIP_TIMES`; there the simulator is copied twice and one copy's
tangent angle theta is changed by ``eps exp(-(s / 0.3 m)^2)`` (:data:`TIP_EPSILONS`), a
bend of the first ~0.5 m of line, the rest of its state as it was. Both copies then step on
with the same settings; the script prints the largest distance between their lines at the
times of :data:`TIP_LATER`, over the distance the change made at once. Two sizes of eps give
the same factors while the perturbation stays linear; the factor is then mostly the cast's
(the two settings agree on when, and within 2.5x on how much: results/sensitivity.md), and a
discretisation error left near the rod tip at that time grows by about as much.

Through the turnover (:data:`SETTINGS`): each setting is run twice, as given and with the
fly's mass larger by the relative amount :data:`EPSILON`. Same solver, same fixed time
steps, so the two runs differ only by the perturbation. At every output time (10 ms) the
script prints the largest distance between the two lines (same grid, point by point) and,
for the unperturbed run, the smallest tension along the line. A negative tension is
compression; a compressed elastica buckles at a rate up to
``sigma = |T| / (2 sqrt(EJ mu))`` (wavenumber ``k^2 = |T| / (2 EJ)``), which the script
prints with the line's EJ and mu where that tension is. The growth rate of the separation
over a window, ``ln(d(t2) / d(t1)) / (t2 - t1)``, is printed per window (50-100 ms).

A second-order discretisation error of size e at time t1 is such a perturbation: it leaves
the cast e * d(t2) / d(t1) off at t2 (while it stays small). The amplification from 0.95 s
to the end of the cast is what sets how accurate a run must be at 0.95 s to be within 2 cm
at 1.13 s.
"""

from __future__ import annotations

import argparse
import copy

import _common
import numpy as np

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.cast import run_cast
from flycast_ros.core.model import THETA
from flycast_ros.core.simulation import Simulator

EPSILON = 1e-8  # relative change of the fly's mass
SETTINGS = (
    {"solver.ds": 0.01, "solver.time_scheme": "bdf2", "schedule.type": "fixed",
     "schedule.dt": 2e-4},
    {"solver.ds": 0.0033, "solver.time_scheme": "bdf2", "schedule.type": "fixed",
     "schedule.dt": 2e-4},
)  # fmt: skip
QUICK = SETTINGS[:1]
WINDOWS = (0.3, 0.4, 0.45, 0.5, 0.55, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0, 1.05, 1.1, 1.13)

TIP_SETTINGS = (  # the converged scenario defaults on half their step; the box scheme
    {"solver.ds": 0.02, "solver.discretisation": "hermite_simpson",
     **_common.generalized_alpha(0.5), "schedule.type": "fixed", "schedule.dt": 2e-4},
    {"solver.ds": 0.01, "solver.discretisation": "box", "solver.time_scheme": "bdf2",
     "schedule.type": "fixed", "schedule.dt": 2e-4},
)  # fmt: skip
TIP_TIMES = (0.3, 0.45, 0.48, 0.5, 0.51, 0.52, 0.55, 0.6, 0.65, 0.7)  # s: when the shape is changed
TIP_LATER = (0.52, 0.54, 0.56, 0.6, 0.65, 0.7, 0.8, 0.94)  # s: where the separation is read
TIP_EPSILONS = (1e-5, 1e-4)  # rad
TIP_WIDTH = 0.3  # m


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
    ej, mu = model.grid.bending_stiffness, model.grid.mass_per_length  # [nn]
    tension = base["tension"]
    t_min = np.min(tension, axis=1)
    lines = [f"### ds {settings['solver.ds']} m, BDF2, fixed dt {settings['schedule.dt']} s "
             f"({model.n_nodes} nodes)", "",
             "| window (s) | separation at start (m) | at end (m) | growth rate (1/s) | "
             "least tension in window (N) | buckling rate sigma there (1/s) |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for t1, t2 in zip(WINDOWS[:-1], WINDOWS[1:], strict=True):
        i, k = int(np.argmin(np.abs(t - t1))), int(np.argmin(np.abs(t - t2)))
        rate = np.log(d[k] / d[i]) / (t[k] - t[i]) if d[i] > 0 and d[k] > 0 else np.nan
        frame, point = np.unravel_index(np.argmin(tension[i : k + 1]), tension[i : k + 1].shape)
        least = float(tension[i + frame, point])
        sigma = -least / (2.0 * np.sqrt(ej[point] * mu[point])) if least < 0 else 0.0
        lines.append(f"| {t1:.2f}-{t2:.2f} | {d[i]:.2e} | {d[k]:.2e} | {rate:.0f} | "
                     f"{least:+.3f} at s = {base['s'][point]:.2f} m | {sigma:.0f} |")  # fmt: skip
    late = (t_min < 0.0) & (t > 0.7)
    onset = t[np.argmax(late)] if np.any(late) else np.nan
    i95, iend = int(np.argmin(np.abs(t - 0.95))), t.size - 1
    lines += ["", f"First output time after 0.7 s with compression somewhere on the line: "
              f"{onset:.2f} s. Amplification of the separation from 0.95 s to "
              f"{t[iend]:.2f} s: {d[iend] / d[i95]:.0f}x. EJ and mu of sigma: the line's at "
              "the point of least tension.", ""]  # fmt: skip
    print("\n".join(lines))
    return lines


def _tip_bend(sim: Simulator, eps: float) -> None:
    """Bend the line near the rod tip: theta += eps exp(-(s / TIP_WIDTH)^2), in the state and
    in the levels the time scheme steps from (BDF2 keeps the one before too)."""
    bend = eps * np.exp(-((sim.model.grid.s / TIP_WIDTH) ** 2))
    sim.y[:, THETA] += bend
    sim.history.theta = sim.history.theta + bend
    if sim.history.previous is not None:
        sim.history.previous.theta = sim.history.previous.theta + bend


def _distance(a: Simulator, b: Simulator) -> float:
    """Largest distance (m) between two simulators' lines, point by point."""
    return float(np.max(np.hypot(*(a.positions() - b.positions()).T)))


def tip_growth(settings: dict, eps: float) -> dict[float, list[float]]:
    """For each time of :data:`TIP_TIMES`: the separation at each later time of
    :data:`TIP_LATER` over the separation the bend made at once (NaN where not later)."""
    scenario = load_scenario(_common.BENCHMARK, settings)
    base = build_simulator(scenario)
    growth = {}
    for t_p in TIP_TIMES:
        base.advance_to(t_p, scenario.rod_tip)
        a, b = copy.deepcopy(base), copy.deepcopy(base)
        _tip_bend(b, eps)
        d0, row = _distance(a, b), []
        for t in TIP_LATER:
            if t <= t_p + 1e-9:
                row.append(np.nan)
                continue
            a.advance_to(t, scenario.rod_tip)
            b.advance_to(t, scenario.rod_tip)
            row.append(_distance(a, b) / d0)
        growth[t_p] = row
    return growth


def tip_table(settings: dict) -> list[str]:
    """The markdown rows of the rod-tip bend at one setting, for each eps."""
    scheme = settings["solver.time_scheme"]
    if scheme == "generalized_alpha":
        scheme = f"generalised-alpha {settings['solver.rho_infinity']}"
    lines = [f"### ds {settings['solver.ds']} m, {settings['solver.discretisation']}, {scheme}, "
             f"fixed dt {settings['schedule.dt']} s", "",
             "| bend at (s) | eps (rad) | " + " | ".join(f"{t:.2f} s" for t in TIP_LATER) + " |",
             "|---|---|" + "---|" * len(TIP_LATER)]  # fmt: skip
    for eps in TIP_EPSILONS:
        for t_p, row in tip_growth(settings, eps).items():
            cells = " | ".join("" if np.isnan(g) else f"{g:.0f}x" for g in row)
            lines.append(f"| {t_p:.2f} | {eps:g} | {cells} |")
    lines.append("")
    print("\n".join(lines))
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the coarse setting only")
    parser.add_argument("--out", default="sensitivity.md")
    args = parser.parse_args()
    lines = [f"{_common.machine()}.", "", "## A bend near the rod tip", "",
             f"theta changed by eps exp(-(s / {TIP_WIDTH} m)^2) at the time in the first "
             "column; the cells are the largest distance between the bent and the unbent line "
             "at each later time, over the distance the bend made at once.", ""]  # fmt: skip
    for settings in TIP_SETTINGS[:1] if args.quick else TIP_SETTINGS:
        lines += tip_table(settings)
    lines += ["## The fly's mass", "",
              f"Two runs per setting, the second with the fly's mass larger by {EPSILON:g} "
              "(relative); separation = the largest distance between their lines.", ""]  # fmt: skip
    for settings in QUICK if args.quick else SETTINGS:
        lines += table(settings)
    _common.write(args.out, "Sensitivity of the benchmark cast to a small perturbation",
                  "\n".join(lines) + "\n")  # fmt: skip


if __name__ == "__main__":
    main()
