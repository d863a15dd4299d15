"""When in the benchmark cast the error of the accuracy target's candidate is made (issue 5,
target 1): the candidate's steps made finer or coarser in one phase of the cast at a time.

    .venv/bin/python benchmarks/error_origin.py [--out FILE]

Method
------
The candidate of :mod:`accuracy_cost` that meets the accuracy target most cheaply
(Hermite-Simpson at ds 2 cm, generalised-alpha 0.5, fixed 0.4 ms steps) is run with
piecewise-constant steps (:data:`PHASES`): each row changes the step in the phases it names
(the stroke, 0-0.5 s; the stop, when the line near the rod tip goes into compression and the
loop forms, 0.5-0.65 s; the loop's travel, 0.65 s on) and keeps 0.4 ms elsewhere; no step
crosses a phase's start. Errors as :mod:`accuracy_cost` defines them, against its cached
reference (made there if missing, ~4 min): the largest distance between the lines, matched
by arc length, at 0.55 s, 0.60 s and the Figure 7 times up to 0.94 s, and the RMS rod-tip
tension difference over 0-0.95 s relative to the reference's peak. Newton iterations count
the cost (the wall time of one run is as noisy as the machine).

A phase whose finer steps lower the error at 0.94 s is one where the candidate's error is
made; :mod:`sensitivity` measures how much the cast amplifies what is left near the rod tip
at each time.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import _common
import accuracy_cost as ac
import numpy as np

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.cast import run_cast
from flycast_ros.core.rod_tip import RodTipMotion
from flycast_ros.core.schedule import StepOutcome

CANDIDATE = _common.CANDIDATE
STOP, LOOP = 0.5, 0.65  # s: the starts of the stop and of the loop's travel
PHASES = (  # (label, [(start time s, step s), ...])
    ("0.4 ms throughout (the candidate)", [(0.0, 4e-4)]),
    ("0.2 ms throughout", [(0.0, 2e-4)]),
    ("0.2 ms in the stroke", [(0.0, 2e-4), (STOP, 4e-4)]),
    ("0.2 ms from the stop on", [(0.0, 4e-4), (STOP, 2e-4)]),
    ("0.2 ms in the stop", [(0.0, 4e-4), (STOP, 2e-4), (LOOP, 4e-4)]),
    ("0.2 ms in the loop's travel", [(0.0, 4e-4), (LOOP, 2e-4)]),
    ("0.1 ms at 0.45-0.56 s", [(0.0, 4e-4), (0.45, 1e-4), (0.56, 4e-4)]),
    ("1 ms in the stroke", [(0.0, 1e-3), (STOP, 4e-4)]),
    ("1 ms in the stroke, 0.2 ms in the stop", [(0.0, 1e-3), (STOP, 2e-4), (LOOP, 4e-4)]),
    ("0.6 ms from the loop on", [(0.0, 4e-4), (LOOP, 6e-4)]),
)
TIMES = (0.55, 0.60, 0.65, 0.69, 0.74, 0.80, 0.86, 0.94)  # s


@dataclass
class PiecewiseSchedule:
    """Fixed steps by phase: ``pieces`` [(start time s, step s), ...] in time order; a step
    is cut short where the next phase starts."""

    pieces: list[tuple[float, float]]

    def propose(self, t: float, rod_tip: RodTipMotion) -> float:
        """The phase's step, not past the next phase's start."""
        dt = next(step for start, step in reversed(self.pieces) if t >= start - 1e-12)
        later = [start for start, _ in self.pieces if start > t + 1e-12]
        return min(dt, later[0] - t) if later else dt

    def accept(self, outcome: StepOutcome) -> bool:
        """Fixed steps are always accepted."""
        return True

    def reset(self) -> None:
        """Nothing to forget."""


def run_phases(pieces: list[tuple[float, float]]) -> dict:
    """The candidate's cast on the schedule ``pieces``: its arrays."""
    scenario = load_scenario(_common.BENCHMARK, CANDIDATE)
    sim = build_simulator(scenario)
    sim.schedule = PiecewiseSchedule(pieces)
    result = run_cast(sim, scenario.rod_tip, ac.CONVERGED_UNTIL, scenario.get("output.interval"))
    return result.arrays()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="error_origin.md")
    args = parser.parse_args()
    ref = ac.run(ac.REFERENCE_LADDER[-1])
    head = " | ".join(f"{t:.2f} s" for t in TIMES)
    lines = [f"{_common.machine()}.", "",
             f"{ac.describe(CANDIDATE)}, to {ac.CONVERGED_UNTIL} s, with the step changed by "
             f"phase (stroke 0-{STOP} s, stop {STOP}-{LOOP} s, loop's travel from {LOOP} s). "
             "Distance from the reference's line (cm) at each time; rod-tip tension RMS error "
             "over 0-0.95 s (% of the reference's peak).", "",
             f"| schedule | accepted steps | Newton iterations | {head} | tension (%) |",
             "|---|---|---|" + "---|" * len(TIMES) + "---|"]  # fmt: skip
    for label, pieces in PHASES:
        data = run_phases(pieces)
        cells = " | ".join(f"{100 * ac.shape_distance(data, ref, t):.2f}" for t in TIMES)
        tension = 100 * ac.tension_error(data, ref, ac.CONVERGED_UNTIL)
        iterations = int(np.sum(data["step_iterations"]))
        lines.append(f"| {label} | {data['step_t'].size} | {iterations} | {cells} | "
                     f"{tension:.2f} |")  # fmt: skip
        print(lines[-1], flush=True)
    _common.write(args.out, "Where the candidate's error is made", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
