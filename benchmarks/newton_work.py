"""How much Newton work the candidate's accuracy needs (issue 5, target 1).

    .venv/bin/python benchmarks/newton_work.py [--repeat 3]

Why
---
Target 1's candidate takes 3.5 Newton iterations a step on fixed 0.4 ms steps, to the
remaining-error target of the stopping rule (66) (`cost_breakdown.md`). Is that work
needed for the candidate's 1.49 cm, or would fewer linear solves a step give the same line,
and would a scheme of higher order then pay (`esdirk_probe.md`: converged, it does not)?
This probe caps the Newton loop and measures the line that results. It is a probe, not a
mode of the package: a capped loop accepts a step without knowing that it converged.

Method
------
- :class:`CappedNewton` wraps the candidate's block solver: at most ``iterations`` Newton
  iterations a solve (the package's compiled loop; it stops sooner where its own rule
  finds the solve converged), the last iterate accepted whatever its change, the Jacobian
  evaluated and factorised at the first iterate of every ``jacobian_every``-th solve and
  where the package's rule asks for it, the kept factors used otherwise.
- Generalised-alpha (rho_infinity 0.5) on the candidate's 0.4 ms steps over the whole
  1.13 s cast, and ESDIRK4 (`esdirk_probe.py`: a solve a stage) on 1.667 ms steps to
  0.95 s, each capped and not; errors against `accuracy_cost.md`'s reference (cached in
  out/accuracy_cost/; made by accuracy_cost.py) as that script defines them, to 0.94 s
  for the line and 0.95 s for the rod-tip tension, where the reference is converged; the
  line also at the whole cast's Figure 7 times (to 1.13 s) for generalised-alpha.
- The work a solve does is counted (iterations, factorisations; they do not depend on the
  machine). Wall times are the least of ``--repeat`` casts, on one core; they drift with
  the machine by 1.5x and more, the counts do not.

Prints the table and writes benchmarks/results/newton_work.md.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import _common
import accuracy_cost as ac
import esdirk_probe as ep
import numpy as np

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.cast import run_cast
from flycast_ros.core.model import LineModel
from flycast_ros.core.solvers import block
from flycast_ros.core.solvers.collocation import HermiteSimpson
from flycast_ros.core.solvers.common import SolveResult, cached_workspace
from flycast_ros.core.time_scheme import TimeDerivatives

ESDIRK_DT = 1 / 600  # s: ESDIRK4 within 2 cm, about the candidate's error (esdirk_probe.md)
CAPS = [(None, 1), (1, 1), (2, 1), (1, 2), (2, 2), (3, 3)]
"""(iterations, jacobian_every) of the generalised-alpha rows; None: the package's loop."""
ESDIRK_CAPS = [(None, 1), (1, 1), (2, 1)]


@dataclass
class CappedNewton:
    """The block solver ``solver`` with at most ``iterations`` Newton iterations a solve, its
    last iterate accepted, a fresh Jacobian every ``jacobian_every`` solves (see Method)."""

    solver: block.BlockSolver
    iterations: int
    jacobian_every: int
    solves: int = 0

    @property
    def discretisation(self):
        """The wrapped solver's discretisation, which the simulator asks for."""
        return self.solver.discretisation

    def solve(self, model: LineModel, td: TimeDerivatives, tip_velocity: np.ndarray,
              y_guess: np.ndarray) -> SolveResult:  # fmt: skip
        """As :meth:`~flycast_ros.core.solvers.common.ReusingNewtonSolver.solve`, capped."""
        s, y = self.solver, np.array(y_guess, dtype=float)
        ws = cached_workspace(s.workspace_type(), y.shape[0])
        kept = self.solves % self.jacobian_every != 0 and ws.factors_of is model
        self.solves += 1
        status, iterations, change, factorizations = block._newton_solve(
            s.discretisation.name == HermiteSimpson.name, y,
            (td.c, td.omega_const, td.alpha_const, td.accel_const), model.section_arrays,
            np.asarray(tip_velocity, dtype=float), model.fly_parameters, ws.F, ws.J,
            s.discretisation.interval(model), ws.R, ws.A, ws.B, ws.W, ws.piv, ws.final,
            ws.final_piv, ws.top, ws.z, ws.dy, ws.y_new, s.newton.floor_vector(),
            s.newton.tolerance, s.max_theta_step, self.iterations, True, kept,
        )  # fmt: skip
        accepted = status in (block._CONVERGED, block._BUDGET)
        ws.factors_of = model if accepted else None
        return SolveResult(y, accepted, iterations, change, {}, factorizations)


def _label(iterations: int | None, every: int) -> str:
    if iterations is None:
        return "the package's Newton loop (tolerance 1e-3)"
    jacobian = "a fresh Jacobian every solve" if every == 1 else f"a Jacobian every {every} solves"
    return f"at most {iterations}, {jacobian}"


def _wrap(iterations: int | None, every: int):
    return (lambda solver: solver) if iterations is None else (
        lambda solver: CappedNewton(solver, iterations, every))  # fmt: skip


def alpha_row(ref: dict, iterations: int | None, every: int, repeat: int) -> str:
    """A table row: generalised-alpha on the candidate's steps over the whole cast."""
    scenario = load_scenario(_common.BENCHMARK, _common.CANDIDATE)
    walls = []
    for _ in range(repeat):
        sim = build_simulator(scenario)
        sim.solver = _wrap(iterations, every)(sim.solver)
        res = run_cast(sim, scenario.rod_tip, ac.DURATION, scenario.get("output.interval"))
        walls.append(res.wall_time)
    data, n = res.arrays(), res.step_t.size
    span = ac.CONVERGED_UNTIL
    return (
        f"| generalised-alpha 0.5, 0.4 ms | {_label(iterations, every)} | {n} | "
        f"{res.step_iterations.sum() / n:.2f} | {res.step_factorizations.sum() / n:.2f} | "
        f"{100 * ac.position_error(data, ref, 0.94):.2f} | "
        f"{100 * ac.tension_error(data, ref, span):.3f} | "
        f"{100 * ac.position_error(data, ref):.1f} | {min(walls):.2f} |"
    )


def esdirk_row(ref: dict, iterations: int | None, every: int, repeat: int) -> str:
    """A table row: ESDIRK4 on ESDIRK_DT steps to esdirk_probe.END."""
    overrides = {"solver.ds": 0.02, "solver.discretisation": "hermite_simpson",
                 "schedule.type": "fixed", "schedule.dt": ESDIRK_DT,
                 "solver.time_scheme": "bdf2"}  # fmt: skip  # bdf2: the first step only
    scenario = load_scenario(_common.BENCHMARK, overrides)
    walls = []
    for _ in range(repeat):
        data, wall, counts, steps = ep.probe(scenario, ep.ESDIRK4, ESDIRK_DT,
                                             _wrap(iterations, every))  # fmt: skip
        walls.append(wall)
    stages = counts.solves
    return (
        f"| esdirk4, {1e3 * ESDIRK_DT:.3f} ms | {_label(iterations, every)} | {steps} | "
        f"{counts.iterations / stages:.2f} a stage | "
        f"{counts.factorizations / stages:.2f} a stage | "
        f"{100 * ac.position_error(data, ref, 0.94):.2f} | "
        f"{100 * ac.tension_error(data, ref, ep.END):.3f} | | {min(walls):.2f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="casts per row (least wall)")
    parser.add_argument("--out", default="newton_work.md")
    args = parser.parse_args()
    ref = ac.run(ac.REFERENCE_LADDER[-1])
    ac.run({"solver.ds": 0.5, "duration": 0.01}, fresh=True)  # compile the kernels first
    lines = [
        f"{_common.machine()}. Hermite-Simpson at ds 0.02 m, block solver; errors against "
        "accuracy_cost.md's reference: position the largest distance at the Figure 7 times "
        "to 0.94 s (and to 1.13 s), tension the RMS of the rod-tip tension to 0.95 s (% of "
        f"the reference's peak). Wall: the least of {args.repeat} casts (generalised-alpha "
        "to 1.13 s, ESDIRK4 to 0.95 s).",
        "",
        "| scheme | Newton iterations a solve | steps | iterations a step | factorisations "
        "a step | position error to 0.94 s (cm) | tension error (%) | position error to "
        "1.13 s (cm) | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for iterations, every in CAPS:
        lines.append(alpha_row(ref, iterations, every, args.repeat))
        print(lines[-1], flush=True)
    for iterations, every in ESDIRK_CAPS:
        lines.append(esdirk_row(ref, iterations, every, args.repeat))
        print(lines[-1], flush=True)
    table = "\n".join(lines) + "\n"
    print(table)
    _common.write(args.out, "How much Newton work the candidate's accuracy needs", table)


if __name__ == "__main__":
    main()
