"""Where target 1's candidate spends its wall time: chord iterations, iterations on a fresh
Jacobian and the step around them, phase by phase of the benchmark cast.

    .venv/bin/python benchmarks/cost_breakdown.py [--at 0.7] [--repeat 30] [--casts 3]
        [--out cost_breakdown.md]

1. Casts target 1's candidate (``_common.CANDIDATE``) over the whole 1.13 s, ``--casts``
   times after the kernels are loaded (wall time: the best run's, of which the time inside
   the compiled Newton loop is timed call by call), and counts the accepted steps, Newton
   iterations and factorisations in each phase of the cast (:data:`PHASES`).
2. Times the pieces, best of ``--repeat`` batches, each batch a compiled loop of calls (no
   Python dispatch, as inside the Newton loop), on the step after ``--at`` s:
   - a chord iteration: residual, end conditions, back substitution and midpoint updates
     (:func:`~flycast_ros.core.solvers.block._newton_update`), then
     :func:`~flycast_ros.core.solvers.common.apply_update`;
   - an iteration on a fresh Jacobian: the Jacobian evaluated and factorised with the
     residual (:func:`~flycast_ros.core.solvers.block._evaluate_and_factorise`), then the
     update without evaluating the residual again, then ``apply_update``;
   and the step around the solve, per step: ``run_cast`` over the cast's first 0.1 s with
   the compiled Newton loop replaced by a stub that takes the guess as the solution at once
   (time rates, predictor, guess, velocities, the next level, the recording: the same work
   at any state of the line, but with the caches warm that the Newton loop would cool).
3. Composes (iterations - factorisations) x t_chord + factorisations x t_fresh + steps x
   t_step, by phase and in all, and sets it beside the measured wall time, inside the
   Newton loop and around it. The pieces are the machine's best state on one frozen step,
   so the composition is usually below the measured times; the split it gives is the point.

Prints the tables and writes benchmarks/results/cost_breakdown.md.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import _common  # noqa: F401  (one core, before numpy)
import numba  # noqa: E402
import numpy as np  # noqa: E402

from flycast_ros.config.scenario import Scenario, build_simulator, load_scenario  # noqa: E402
from flycast_ros.core.cast import CastResult, run_cast  # noqa: E402
from flycast_ros.core.solvers import block  # noqa: E402
from flycast_ros.core.solvers.common import apply_update, cached_workspace  # noqa: E402

PHASES = (("stroke", 0.0, 0.5), ("stop", 0.5, 0.65), ("loop's travel", 0.65, 0.95),
          ("turnover", 0.95, 1.13))  # fmt: skip
"""(name, start s, end s): the phases of error_origin.md, and the stretch after 0.95 s where
the reference is no longer converged."""


@numba.njit(nogil=True, error_model="numpy")
def _chord_iterations(n, simpson, y, rates, sections, v_tip, fly, F, J, h, R, A, B, W, piv,
                      final, final_piv, top, z, dy, max_theta_step, floors, y_new):  # fmt: skip
    """``n`` chord iterations' work at y (y is left as it was: the updates go to y_new)."""
    for _ in range(n):
        update = block._newton_update(simpson, y, rates, sections, v_tip, fly, F, J, h, R, A, B,
                                      W, piv, final, final_piv, top, z, dy, True)  # fmt: skip
        apply_update(y, update, max_theta_step, floors, y_new)


@numba.njit(nogil=True, error_model="numpy")
def _fresh_iterations(n, simpson, y, rates, sections, v_tip, fly, F, J, h, R, A, B, W, piv,
                      final, final_piv, top, z, dy, max_theta_step, floors, y_new):  # fmt: skip
    """``n`` iterations' work on a fresh Jacobian at y (y is left as it was)."""
    for _ in range(n):
        block._evaluate_and_factorise(simpson, y, rates, sections, v_tip, fly, F, J, h, R, A, B,
                                      W, piv, final, final_piv)  # fmt: skip
        update = block._newton_update(simpson, y, rates, sections, v_tip, fly, F, J, h, R, A, B,
                                      W, piv, final, final_piv, top, z, dy, False)  # fmt: skip
        apply_update(y, update, max_theta_step, floors, y_new)


def best_time(call: Callable[[int], None], batch: int, repeat: int) -> float:
    """Best mean wall time (s) of one of ``call(batch)``'s ``batch`` repetitions, over
    ``repeat`` calls."""
    call(1)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        call(batch)
        best = min(best, (time.perf_counter() - t0) / batch)
    return best


def piece_times(scenario: Scenario, at: float, repeat: int) -> dict[str, float]:
    """Wall time (s) of a chord iteration and an iteration on a fresh Jacobian on the step
    after ``at`` s, and of the step around the solve (see the module docstring)."""
    sim, td, v_tip, guess = _common.step_after(scenario, at)
    solver, model = sim.solver, sim.model
    ws = cached_workspace(solver.workspace_type(), guess.shape[0])
    args = (solver.discretisation.name == "hermite_simpson", guess,
            (td.c, td.omega_const, td.alpha_const, td.accel_const), model.section_arrays, v_tip,
            model.fly_parameters, ws.F, ws.J, solver.discretisation.interval(model), ws.R, ws.A,
            ws.B, ws.W, ws.piv, ws.final, ws.final_piv, ws.top, ws.z, ws.dy,
            solver.max_theta_step, solver.newton.floor_vector(), ws.y_new)  # fmt: skip
    times = {"fresh": best_time(lambda n: _fresh_iterations(n, *args), 20, repeat),
             "chord": best_time(lambda n: _chord_iterations(n, *args), 50, repeat)}  # fmt: skip
    compiled, stub = block._newton_solve, (lambda *a: (block._CONVERGED, 3, 0.0, 0))
    best = np.inf
    for _ in range(max(3, repeat // 5)):
        stubbed = build_simulator(scenario)
        block._newton_solve = stub  # the guess is taken as the solution, at once
        try:
            result = run_cast(stubbed, scenario.rod_tip, 0.1, scenario.get("output.interval"))
        finally:
            block._newton_solve = compiled
        best = min(best, result.wall_time / result.step_t.size)
    times["step"] = best
    return times


def timed_cast(scenario: Scenario) -> tuple[CastResult, float]:
    """The whole cast (CastResult) and the wall time (s) spent inside the compiled Newton
    loop (:func:`~flycast_ros.core.solvers.block._newton_solve`, timed call by call)."""
    compiled, spent = block._newton_solve, [0.0]

    def timed(*args: object) -> tuple:
        t0 = time.perf_counter()
        out = compiled(*args)
        spent[0] += time.perf_counter() - t0
        return out

    block._newton_solve = timed
    try:
        cast = run_cast(build_simulator(scenario), scenario.rod_tip, scenario.duration,
                        scenario.get("output.interval"))  # fmt: skip
    finally:
        block._newton_solve = compiled
    return cast, spent[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--at", type=float, default=0.7)
    parser.add_argument("--repeat", type=int, default=30)
    parser.add_argument("--casts", type=int, default=3)
    parser.add_argument("--out", default="cost_breakdown.md")
    args = parser.parse_args()
    scenario = load_scenario(_common.BENCHMARK, _common.CANDIDATE)
    run_cast(build_simulator(scenario), scenario.rod_tip, 0.01, 0.01)  # load the kernels
    casts = [timed_cast(scenario) for _ in range(args.casts)]
    cast, in_newton = min(casts, key=lambda c: c[0].wall_time)
    t = piece_times(scenario, args.at, args.repeat)

    def row(label: str, inside: np.ndarray) -> tuple[str, np.ndarray]:
        """The table row of the steps ``inside`` [ns] and its composed times (s) [3]."""
        steps = int(inside.sum())
        its = int(cast.step_iterations[inside].sum())
        facts = int(cast.step_factorizations[inside].sum())
        parts = np.array([(its - facts) * t["chord"], facts * t["fresh"], steps * t["step"]])
        cells = " | ".join(f"{1e3 * p:.0f}" for p in (*parts, parts.sum()))
        per = max(steps, 1)
        return (f"| {label} | {steps} | {its} ({its / per:.2f}) | {facts} "
                f"({facts / per:.3f}) | {cells} |"), parts  # fmt: skip

    rows = [row(f"{name} ({start:g}-{end:g} s)",
                (cast.step_t > start + 1e-9) & (cast.step_t <= end + 1e-9))[0]
            for name, start, end in PHASES]  # fmt: skip
    whole, totals = row("whole cast", np.ones(cast.step_t.size, dtype=bool))
    rows.append(whole)
    share = 100 * totals / totals.sum()
    walls = ", ".join(f"{c.wall_time:.3f}" for c, _ in casts)
    text = "\n".join([
        f"{_common.machine()}.",
        "",
        f"Target 1's candidate ({_common.CANDIDATE}) over the whole cast; the iterations timed "
        f"on the step after {args.at} s, the step around the solve over the first 0.1 s, best "
        f"of {args.repeat} batches (method: the script's docstring).",
        "",
        f"- a chord iteration: {1e6 * t['chord']:.1f} us; an iteration on a fresh Jacobian (its "
        f"evaluation and factorisation included): {1e6 * t['fresh']:.1f} us; the step around "
        f"the solve: {1e6 * t['step']:.1f} us",
        f"- measured wall time of the cast: {cast.wall_time:.3f} s (best of {walls} s), real-time "
        f"factor {scenario.duration / cast.wall_time:.2f}; composed from the pieces: "
        f"{totals.sum():.3f} s (chord iterations {share[0]:.0f} %, iterations on a fresh "
        f"Jacobian {share[1]:.0f} %, the step around them {share[2]:.0f} %)",
        f"- in that cast, measured inside the compiled Newton loop: {in_newton:.3f} s (composed: "
        f"{totals[0] + totals[1]:.3f} s), around it: {cast.wall_time - in_newton:.3f} s "
        f"(composed: {totals[2]:.3f} s)",
        "",
        "| phase | steps | iterations (a step) | factorisations (a step) | chord iterations "
        "(ms) | iterations on a fresh Jacobian (ms) | the step around them (ms) | composed (ms) |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
    ])  # fmt: skip
    print(text)
    _common.write(args.out, "Where the candidate's wall time goes (issue 5, target 1)", text)


if __name__ == "__main__":
    main()
