"""The soak's casts replayed into the live line (LiveDriver, stepping in this thread) on a fake
clock: the overload policy and the solver's faults, deterministic and without DDS.

    .venv/bin/python benchmarks/live_replay.py --cost 0.0006 [--set NAME:=VALUE ...]
        [--seconds 300] [--seed 6] [--until SECONDS] [--json FILE] [--out live_replay.md]

The input is the soak's plan (``soak.make_plan``: randomised forward casts at 500 Hz with
NaN samples, reordered samples and gaps), offered to LiveDriver tick by tick at the node's
publish rate. Time is a fake clock: it follows the ticks, and every solver attempt (a step
or a retry of one) advances it by ``--cost`` s, so a run stands for a machine on which a
step costs that much (``--cost 0``: infinitely fast), and a run gives the same skips and
faults every time on this machine (numba's and numpy's arithmetic may differ in the last
bit on another CPU, and a violent cast amplifies that). A tick that overruns
still hands LiveDriver the on-time clock value: input is taken tick by tick. Parameters are
the node's (``msg_configs/node.yaml`` and ``--set`` as node_e2e takes them). Prints what
happened (skips, skipped time, solver failures, resets, peak rod-tip force) and the steps
with the largest rod-tip force, and writes the table to benchmarks/results/ (``--out``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import _common
import node_e2e
import numpy as np
import soak

from flycast_ros.config.scenario import build_simulator
from flycast_ros.core.simulation import SolverFailure
from flycast_ros.live.driver import LiveDriver
from flycast_ros.live.stepping import LineStepper, warmed_up
from flycast_ros.live.worker import InlineStepper
from flycast_ros.ros.params import load_node_scenario, validate_settings

SOLVER_KEYS = ("solver.discretisation", "solver.time_scheme", "solver.rho_infinity",
               "solver.ds", "schedule.type", "schedule.dt", "schedule.dt_fine")  # fmt: skip
"""The scenario settings a replay reports (``--json``): what the node parameters made of it."""


class FakeClock:
    """The stepper's clock: the tick's time, plus ``cost`` s per solver attempt."""

    def __init__(self, cost: float) -> None:
        self.cost, self.now = cost, 0.0

    def perf_counter(self) -> float:
        return self.now


class QuietLog:
    """The live line's logger: keeps the errors (solver failures), drops the rest."""

    def __init__(self) -> None:
        self.errors: list[str] = []

    def info(self, message: str) -> None:
        pass

    def warning(self, message: str) -> None:
        pass

    def error(self, message: str) -> None:
        self.errors.append(message)


def replay(params: dict, seconds: float, seed: int, cost: float,
           until: float | None = None) -> dict:  # fmt: skip
    """Run the plan of ``seconds`` through LiveDriver, up to ``until`` s of it (None: all);
    returns counts, the failures' messages and every accepted step's (plan time s, dt s,
    retries, rod-tip force N); plan time is the input time less the plan's first stamp
    (simulation time restarts at a reset)."""
    settings = validate_settings(params)
    clock = FakeClock(cost)
    scenario = load_node_scenario(settings)
    sim = warmed_up(build_simulator(scenario))
    steps: list[tuple[float, float, int, float]] = []
    take_step = sim.step_within

    def costed_step(rod_tip, t_end):
        try:
            report = take_step(rod_tip, t_end)
        except SolverFailure:
            clock.now += cost * (sim.max_retries + 1)  # every attempt failed
            raise
        if report is None:  # no whole step before t_end: none taken
            return None
        clock.now += cost * (1 + report.retries)
        plan_time = sim.time + rod_tip.offset - soak.T0
        steps.append((plan_time, report.dt, report.retries, float(np.hypot(*sim.y[0, 4:6]))))
        return report

    sim.step_within = costed_step
    log = QuietLog()
    stepper = LineStepper(sim, settings.max_lag, settings.buffer_size, log,
                          clock=clock.perf_counter)  # fmt: skip
    live = LiveDriver(InlineStepper(stepper), settings, sim.model.grid.s.size, log)
    plan = soak.make_plan(seconds, seed)
    rate, budget = settings.publish_rate, settings.step_budget
    k, n, tick = 0, plan["stamp"].size, 0
    end = seconds + 0.5 if until is None else min(until, seconds + 0.5)
    while tick / rate <= end:
        now = tick / rate
        clock.now = max(clock.now, now)
        while k < n and plan["send_time"][k] <= now:
            live.offer_twist(plan["stamp"][k], "world", (plan["vx"][k], 0.0, plan["vz"][k]),
                             soak.T0 + now)  # fmt: skip
            k += 1
        out = live.tick(soak.T0 + now, clock.now + budget / rate)
        if out is not None:
            live.published(out)
        tick += 1
    solver = {key: scenario.get(key) for key in SOLVER_KEYS}
    totals = stepper.totals
    counts = {"skips": totals.skips, "solver_failures": totals.solver_failures,
              "resets": totals.resets, "steps": totals.steps, "retries": totals.retries,
              "published": live.telemetry.counts["published"]}  # fmt: skip
    return {"counts": counts, "skipped": totals.skipped, "errors": log.errors,
            "peak_force": live.telemetry.peak_tip_force, "steps": np.array(steps).reshape(-1, 4),
            "solver": solver}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cost", type=float, required=True, help="s of fake time per attempt")
    parser.add_argument("--seconds", type=float, default=300.0)
    parser.add_argument("--seed", type=int, default=6)
    parser.add_argument(
        "--until",
        type=float,
        default=None,
        help="stop after this many s of the plan (default: all of it)",
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the counts here")
    parser.add_argument("--params", type=Path, default=soak.DEFAULT_PARAMS)
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--out", default="live_replay.md")
    args = parser.parse_args()
    params = node_e2e.node_parameters(args.params, args.sets)
    result = replay(params, args.seconds, args.seed, args.cost, args.until)
    steps, counts = result["steps"], result["counts"]
    largest = float(steps[:, 3].max()) if steps.size else 0.0
    if args.json:
        args.json.write_text(json.dumps({
            "counts": counts, "skipped": result["skipped"], "errors": result["errors"],
            "peak_force": result["peak_force"], "largest_step_force": largest,
            "retries": int(steps[:, 2].sum()), "solver": result["solver"],
            "last_plan_time": float(steps[-1, 0]) if steps.size else None}))  # fmt: skip
    top = steps[np.argsort(steps[:, 3])[::-1][:8]] if steps.size else steps
    rows = ["| quantity | value |", "|---|---|",
            f"| fake cost per solver attempt | {args.cost * 1e3:.3f} ms |",
            f"| steps accepted / their retries | {counts['steps']} / {int(steps[:, 2].sum())} |",
            f"| skips / skipped input | {counts['skips']} / {result['skipped']:.2f} s |",
            f"| solver failures / resets | {counts['solver_failures']} / {counts['resets']} |",
            f"| peak rod-tip force (published states) | {result['peak_force']:.1f} N |",
            f"| largest rod-tip force of any step | {largest:.1f} N |"]  # fmt: skip
    worst = ["| plan time (s) | dt (s) | retries | rod-tip force (N) |", "|---|---|---|---|"]
    worst += [f"| {t:.5f} | {dt:.2e} | {int(r)} | {f:.1f} |" for t, dt, r, f in top]
    part = "" if args.until is None else f", the first {args.until:g} s of it"
    text = (
        f"{_common.machine()}.\n\nThe soak's plan (seed {args.seed}, {args.seconds:.0f} s of "
        f"input{part}) into LiveDriver on a fake clock; node parameters: {args.params.name} with "
        f"{args.sets or 'no --set'}.\n\n" + "\n".join(rows) + "\n\nThe steps with the largest "
        "rod-tip force:\n\n"
        + "\n".join(worst)
        + "\n\nSolver failures:\n\n"
        + ("\n".join(f"- {e}" for e in result["errors"]) or "- none")
        + "\n"
    )
    print(text)
    _common.write(args.out, "Live replay on a fake clock", text)


if __name__ == "__main__":
    main()
