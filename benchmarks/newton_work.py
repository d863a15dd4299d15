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
  finds the solve converged), the last iterate accepted whatever its change (the share of
  solves so accepted unconverged is a column), the Jacobian evaluated and factorised at
  the first iterate of every ``jacobian_every``-th solve (and where the package's rule
  asks for it, which needs a third iteration), the kept factors used otherwise.
- Generalised-alpha (rho_infinity 0.5) on the candidate's 0.4 ms steps over the whole
  1.13 s cast, and ESDIRK4 (`esdirk_probe.py`: a solve a stage, five a step) on 1.667 ms
  steps to 0.95 s, each capped and not; errors against `accuracy_cost.md`'s reference
  (cached in out/accuracy_cost/; made by accuracy_cost.py) as that script defines them,
  to 0.94 s for the line and 0.95 s for the rod-tip tension, where the reference is
  converged; the line also at the whole cast's Figure 7 times (to 1.13 s) for
  generalised-alpha; and each capped row's distance from the same scheme's line with the
  package's loop, by the same measure, to 0.94 s.
- The work a solve does is counted (iterations, factorisations; they do not depend on the
  machine) and weighed to 0.95 s at CHORD_US and FRESH_US, the cost of an iteration on kept
  factors and on a fresh Jacobian measured by `cost_breakdown.py` (the ESDIRK4 rows: their
  stages after the first step, which both schemes take alike). Wall times are the least
  of ``--repeat`` casts, on one core; they drift with the machine by 1.5x and more, the
  counts do not.

Prints the table and writes benchmarks/results/newton_work.md.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import _common
import accuracy_cost as ac
import esdirk_probe as ep
import numpy as np

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.cast import run_cast
from flycast_ros.core.model import LineModel
from flycast_ros.core.solvers import block
from flycast_ros.core.solvers.collocation import Discretisation, HermiteSimpson
from flycast_ros.core.solvers.common import SolveResult, cached_workspace
from flycast_ros.core.time_scheme import TimeDerivatives

ESDIRK_DT = 1 / 600  # s: ESDIRK4 within 2 cm, about the candidate's error (esdirk_probe.md)
CAPS = [(None, 1), (1, 1), (2, 1), (1, 2), (2, 2), (3, 3)]
"""(iterations, jacobian_every) of the generalised-alpha rows; None: the package's loop."""
ESDIRK_CAPS = [(None, 1), (1, 1), (2, 1), (2, 5), (3, 5)]
"""The same for ESDIRK4, whose five implicit stages a step share a_ii: every 5 solves is
one Jacobian a step, at its first stage."""
CHORD_US, FRESH_US = 42.4, 142.5
"""us: a chord iteration and an iteration on a fresh Jacobian at 251 nodes
(`cost_breakdown.md`'s pieces, a fast machine state), to weigh the rows' Newton work."""
Wrap = Callable[[block.BlockSolver], Any]


@dataclass
class CappedNewton:
    """The block solver ``solver`` with at most ``iterations`` Newton iterations a solve, its
    last iterate accepted; a fresh Jacobian at the first iterate of every
    ``jacobian_every``-th solve, of a solve after a singular one, and where the package's
    rule asks for one (from a third iteration on: it needs a contraction rate). ``solves``
    counts every solve (a retried step's too), ``unconverged`` those accepted although the
    package's rule had not found them converged."""

    solver: block.BlockSolver
    iterations: int
    jacobian_every: int
    solves: int = 0
    unconverged: int = 0

    @property
    def discretisation(self) -> Discretisation:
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
        self.unconverged += status == block._BUDGET
        accepted = status in (block._CONVERGED, block._BUDGET)
        ws.factors_of = model if accepted else None
        return SolveResult(y, accepted, iterations, change, {}, factorizations)


def _capped(iterations: int | None, every: int) -> Wrap | None:
    """What wraps a row's solver (None: the package's loop, unwrapped)."""
    if iterations is None:
        return None

    def wrap(solver: block.BlockSolver) -> CappedNewton:
        return CappedNewton(solver, iterations, every)

    return wrap


def _label(iterations: int | None, every: int) -> str:
    """The row's Newton loop in words."""
    if iterations is None:
        return "the package's Newton loop (tolerance 1e-3)"
    jacobian = "every solve" if every == 1 else f"every {every} solves"
    rule = " and where the rule asks" if iterations > 2 and every > 1 else ""
    return f"at most {iterations}, a fresh Jacobian {jacobian}{rule}"


def _unconverged(solver: Any) -> str:
    """The share of solves accepted unconverged (%), blank for the package's loop."""
    if not isinstance(solver, CappedNewton):
        return ""
    return f"{100 * solver.unconverged / solver.solves:.0f}"


def _work(iterations: float, factorizations: float) -> str:
    """Newton work (ms) of that many iterations, ``factorizations`` of them on a fresh
    Jacobian, at CHORD_US and FRESH_US."""
    return f"{1e-3 * ((iterations - factorizations) * CHORD_US + factorizations * FRESH_US):.0f}"


def alpha_row(ref: dict, iterations: int | None, every: int, repeat: int,
              loop: dict | None) -> tuple[str, dict]:  # fmt: skip
    """A table row: generalised-alpha on the candidate's steps over the whole cast, its
    distance from ``loop`` (the package's loop's arrays; None: this is that row); and the
    row's arrays."""
    scenario, wrap = load_scenario(_common.BENCHMARK, _common.CANDIDATE), _capped(iterations, every)
    walls = []
    for _ in range(repeat):
        sim = build_simulator(scenario)
        if wrap is not None:
            sim.solver = wrap(sim.solver)
        res = run_cast(sim, scenario.rod_tip, ac.DURATION, scenario.get("output.interval"))
        walls.append(res.wall_time)
    data, n = res.arrays(), res.step_t.size
    apart = "" if loop is None else f"{100 * ac.position_error(data, loop, 0.94):.2f}"
    span = res.step_t <= ep.END + 1e-9
    work = _work(res.step_iterations[span].sum(), res.step_factorizations[span].sum())
    row = (
        f"| generalised-alpha 0.5, 0.4 ms | {_label(iterations, every)} | {n} | "
        f"{res.step_iterations.sum() / n:.2f} | {res.step_factorizations.sum() / n:.2f} | "
        f"{work} | {_unconverged(sim.solver)} | {100 * ac.position_error(data, ref, 0.94):.2f} | "
        f"{apart} | {100 * ac.tension_error(data, ref, ac.CONVERGED_UNTIL):.3f} | "
        f"{100 * ac.position_error(data, ref):.1f} | {min(walls):.2f} |"
    )
    return row, data


def esdirk_row(ref: dict, iterations: int | None, every: int, repeat: int,
               loop: dict | None) -> tuple[str, dict]:  # fmt: skip
    """A table row: ESDIRK4 on ESDIRK_DT steps to esdirk_probe.END (as :func:`alpha_row`;
    iterations and factorisations a stage)."""
    overrides = {"solver.ds": 0.02, "solver.discretisation": "hermite_simpson",
                 "schedule.type": "fixed", "schedule.dt": ESDIRK_DT,
                 "solver.time_scheme": "bdf2"}  # fmt: skip  # bdf2: the first step only
    scenario = load_scenario(_common.BENCHMARK, overrides)
    solvers: list[Any] = []

    def wrap(solver: block.BlockSolver) -> Any:
        solvers.append(solver if capped is None else capped(solver))
        return solvers[-1]

    capped, walls = _capped(iterations, every), []
    for _ in range(repeat):
        data, wall, counts, steps = ep.probe(scenario, ep.ESDIRK4, ESDIRK_DT, wrap)
        walls.append(wall)
    stages = counts.solves
    apart = "" if loop is None else f"{100 * ac.position_error(data, loop, 0.94):.2f}"
    row = (
        f"| esdirk4, {1e3 * ESDIRK_DT:.3f} ms | {_label(iterations, every)} | {steps} | "
        f"{counts.iterations / stages:.2f} a stage | "
        f"{counts.factorizations / stages:.2f} a stage | "
        f"{_work(counts.iterations, counts.factorizations)} | {_unconverged(solvers[-1])} | "
        f"{100 * ac.position_error(data, ref, 0.94):.2f} | {apart} | "
        f"{100 * ac.tension_error(data, ref, ep.END):.3f} | | {min(walls):.2f} |"
    )
    return row, data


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
        "a step | Newton work to 0.95 s (ms, at the pieces' costs) | solves accepted "
        "unconverged (%) | position error to 0.94 s (cm) | distance "
        "from the package's loop's line to 0.94 s (cm) | tension error (%) | position error "
        "to 1.13 s (cm) | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row_of, caps in ((alpha_row, CAPS), (esdirk_row, ESDIRK_CAPS)):
        loop = None
        for iterations, every in caps:
            row, data = row_of(ref, iterations, every, args.repeat, loop)
            loop = data if loop is None else loop
            lines.append(row)
            print(row, flush=True)
    table = "\n".join(lines) + "\n"
    print(table)
    _common.write(args.out, "How much Newton work the candidate's accuracy needs", table)


if __name__ == "__main__":
    main()
