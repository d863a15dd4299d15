"""Accuracy against cost of the benchmark cast, both solvers, over ds, time step and scheme.

    .venv/bin/python benchmarks/accuracy_cost.py [--quick] [--out FILE]

Method
------
1. Reference: the benchmark cast (msg_configs/benchmark.yaml, 1.13 s) at the finest
   settings of :data:`REFERENCE_LADDER`, with the block solver and again with the banded
   solver (their largest difference is printed: both solve the same equations). The two
   coarser rungs of the ladder estimate the reference's own error: with second order in ds
   and dt, the finest rung's error is about a third of its difference from the next one.
2. Candidates (:data:`CANDIDATES`, ``--quick`` a few of them): each run once, in this process,
   on one core, after the kernels are compiled; wall time of the stepping only
   (:func:`flycast_ros.core.cast.run_cast`), real-time factor = 1.13 s / wall.
3. Errors against the reference, as issue 5 defines them:
   - position: the largest distance between the candidate's line and the reference's,
     matched by arc length, at the Figure 7 times (0.65 ... 1.13 s);
   - tension: the RMS over 0..1.13 s (1 ms grid, linear interpolation of every accepted
     step) of the rod-tip tension difference, relative to the reference's peak rod-tip
     tension.
   A candidate meets the accuracy target with position error <= 2 cm and tension error
   <= 5 %; the target of issue 5 is then a real-time factor >= 3 for the cheapest of them.

Runs are cached in out/accuracy_cost/ (one .npz per setting; delete to rerun); wall times
come from the run that made the file, so a table assembled from an old cache mixes
machine states; ``--fresh`` reruns the candidates. Prints the table and writes it to
benchmarks/results/accuracy_cost.md.
"""

from __future__ import annotations

import argparse
import time

import _common
import numpy as np

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.cast import run_cast
from flycast_ros.core.simulation import SolverFailure

FIG7_TIMES = (0.65, 0.69, 0.74, 0.80, 0.86, 0.94, 1.03, 1.13)
DURATION = 1.13
POSITION_TARGET = 0.02  # m
TENSION_TARGET = 0.05  # of the reference's peak rod-tip tension
CONVERGED_UNTIL = 0.95  # s: the reference ladder agrees to < 1 mm and 0.01 % up to here
CACHE = _common.ROOT / "out" / "accuracy_cost"

REFERENCE_LADDER = (  # coarse to fine; the last is the reference
    {"solver.ds": 0.005, "solver.time_scheme": "bdf2", "schedule.type": "fixed",
     "schedule.dt": 5e-5},
    {"solver.ds": 0.0025, "solver.time_scheme": "bdf2", "schedule.type": "fixed",
     "schedule.dt": 5e-5},
    {"solver.ds": 0.0025, "solver.time_scheme": "bdf2", "schedule.type": "fixed",
     "schedule.dt": 2.5e-5},
)  # fmt: skip

_ADAPTIVE = {"schedule.type": "adaptive"}
_BDF2 = {"solver.time_scheme": "bdf2"}
_NEWMARK = {"solver.time_scheme": "newmark"}
_TIGHT = {"schedule.theta_tolerance": 0.002, "schedule.velocity_tolerance": 0.05}
CANDIDATES = (
    [{"solver.ds": ds, **_NEWMARK, "schedule.type": "fixed", "schedule.dt": 0.005}
     for ds in (0.1, 0.05)]  # the live node's class (msg_configs/node.yaml: ds 0.05)
    + [{"solver.ds": ds, **_NEWMARK, **_ADAPTIVE} for ds in (0.02, 0.01)]  # benchmark.yaml
    + [{"solver.ds": ds, **_BDF2, **_ADAPTIVE} for ds in (0.01, 0.005, 0.0033)]
    + [{"solver.ds": ds, **_BDF2, **_ADAPTIVE, **_TIGHT} for ds in (0.005, 0.0033)]
    + [{"solver.ds": ds, **_BDF2, "schedule.type": "fixed", "schedule.dt": 2e-4}
       for ds in (0.01, 0.005, 0.0033)]
    + [{"solver.ds": 0.0033, **_BDF2, "schedule.type": "fixed", "schedule.dt": 1e-4}]
    + [{"solver.ds": ds, **_BDF2, "schedule.type": "fixed", "schedule.dt": 2e-4,
        "solver.method": "banded"} for ds in (0.01, 0.0033)]  # the other Newton solver
)  # fmt: skip
QUICK = [{"solver.ds": 0.02, **_BDF2, **_ADAPTIVE}, {"solver.ds": 0.01, **_NEWMARK, **_ADAPTIVE}]
SOLVER_CHECK = {"solver.ds": 0.02, **_BDF2, **_ADAPTIVE}  # run with each of SOLVERS
SOLVERS = ("block", "banded", "shooting")


def tag(settings: dict) -> str:
    """A file name for a settings dict."""
    return "_".join(f"{k.split('.')[-1]}-{v}" for k, v in sorted(settings.items()))


def run(settings: dict, fresh: bool = False) -> dict | None:
    """The cast's arrays at ``settings`` (cached), with 'wall' (s); None if a step failed."""
    path = CACHE / f"{tag(settings)}.npz"
    if path.exists() and not fresh:
        return dict(np.load(path))
    scenario = load_scenario(_common.BENCHMARK, settings)
    sim = build_simulator(scenario)
    try:
        result = run_cast(sim, scenario.rod_tip, DURATION, scenario.get("output.interval"))
    except SolverFailure as exc:
        print(f"  {tag(settings)}: {exc}")
        return None
    data = result.arrays() | {"nodes": np.array(sim.model.n_nodes)}
    CACHE.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **data)
    print(f"  ran {tag(settings)}: {result.wall_time:.2f} s wall, {result.step_t.size} steps")
    return data


def shape_distance(run_: dict, ref: dict, t: float) -> float:
    """Largest distance (m) between the lines at time ``t``, matched by arc length."""
    i, k = int(np.argmin(np.abs(run_["t"] - t))), int(np.argmin(np.abs(ref["t"] - t)))
    x = np.interp(ref["s"], run_["s"], run_["x"][i])
    z = np.interp(ref["s"], run_["s"], run_["z"][i])
    return float(np.max(np.hypot(x - ref["x"][k], z - ref["z"][k])))


def position_error(run_: dict, ref: dict, t_end: float = DURATION) -> float:
    """Largest :func:`shape_distance` (m) over the Figure 7 times up to ``t_end``."""
    return max(shape_distance(run_, ref, t) for t in FIG7_TIMES if t <= t_end + 1e-9)


def tip_tension(run_: dict, grid: np.ndarray) -> np.ndarray:
    """Rod-tip tension (N) of every accepted step, interpolated on ``grid`` (s); 0 at rest."""
    t = np.concatenate(([0.0], run_["step_t"]))
    tension = np.concatenate(([run_["tension"][0, 0]], run_["step_tip_tension"]))
    return np.interp(grid, t, tension)


def tension_error(run_: dict, ref: dict, t_end: float = DURATION) -> float:
    """RMS rod-tip tension difference over 0..``t_end``, relative to the reference's peak
    over the same span."""
    grid = np.linspace(0.0, t_end, int(round(t_end / 1e-3)) + 1)
    t_ref = tip_tension(ref, grid)
    rms = np.sqrt(np.mean((tip_tension(run_, grid) - t_ref) ** 2))
    return float(rms / np.max(np.abs(t_ref)))


def describe(settings: dict) -> str:
    """Short human-readable settings."""
    parts = [f"ds {settings['solver.ds']}", settings.get("solver.time_scheme", "newmark")]
    if settings.get("schedule.type") == "fixed":
        parts.append(f"fixed dt {settings['schedule.dt']}")
    else:
        parts.append(f"adaptive (tolerances {settings.get('schedule.theta_tolerance', 0.02)} rad, "
                     f"{settings.get('schedule.velocity_tolerance', 0.5)} m/s)")  # fmt: skip
    parts.append(settings.get("solver.method", "block"))
    return ", ".join(parts)


def _errors(data: dict, ref: dict) -> tuple[float, float, float, float]:
    """(position, tension) errors over the converged span, then over the whole cast."""
    return (position_error(data, ref, CONVERGED_UNTIL), tension_error(data, ref, CONVERGED_UNTIL),
            position_error(data, ref), tension_error(data, ref))  # fmt: skip


def _reference_section(ladder: list[dict], banded_ref: dict) -> list[str]:
    ref = ladder[-1]
    lines = ["## Reference", "",
             f"Reference: {describe(REFERENCE_LADDER[-1])} ({int(ref['nodes'])} nodes, "
             f"{ref['step_t'].size} steps, {float(ref['wall_time']):.0f} s wall). The same "
             "settings with the banded solver differ from it by "
             f"{position_error(banded_ref, ref):.1e} m and "
             f"{100 * tension_error(banded_ref, ref):.1e} % (both solve the same equations).",
             "", "Distance (m) of the coarser rungs from the reference, at the Figure 7 times, and "
             "RMS rod-tip tension difference (% of the reference's peak) over 0-0.95 s and "
             "0-1.13 s:", "",
             "| rung | " + " | ".join(f"{t:.2f} s" for t in FIG7_TIMES) + " | tension 0-0.95 s "
             "| tension 0-1.13 s |", "|---" * (len(FIG7_TIMES) + 3) + "|"]  # fmt: skip
    for data, settings in zip(ladder[:-1], REFERENCE_LADDER[:-1], strict=True):
        dist = " | ".join(f"{shape_distance(data, ref, t):.4f}" for t in FIG7_TIMES)
        lines.append(f"| {describe(settings)} | {dist} | "
                     f"{100 * tension_error(data, ref, CONVERGED_UNTIL):.2f} | "
                     f"{100 * tension_error(data, ref):.2f} |")  # fmt: skip
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="two candidates only")
    parser.add_argument("--fresh", action="store_true", help="rerun cached candidates")
    parser.add_argument("--out", default="accuracy_cost.md")
    args = parser.parse_args()
    run({"solver.ds": 0.5, "duration": 0.01}, fresh=True)  # compile the kernels first
    ladder = [run(s) for s in REFERENCE_LADDER]
    ref = ladder[-1]
    lines = [f"{_common.machine()}.", ""]
    lines += _reference_section(ladder, run({**REFERENCE_LADDER[-1], "solver.method": "banded"}))
    candidates = QUICK if args.quick else CANDIDATES
    candidates = candidates + [{**SOLVER_CHECK, "solver.method": m} for m in SOLVERS]
    rows = []
    for settings in candidates:
        data = run(settings, fresh=args.fresh)
        if data is None:
            rows.append((np.inf, describe(settings), "-", "-", "failed", "-", "-", "-", "-", "-",
                         False))  # fmt: skip
            continue
        wall = float(data["wall_time"])
        pos, ten, pos_all, ten_all = _errors(data, ref)
        ok = pos <= POSITION_TARGET and ten <= TENSION_TARGET
        rows.append((wall, describe(settings), int(data["nodes"]), data["step_t"].size,
                     f"{wall:.2f}", f"{DURATION / wall:.2f}", f"{100 * pos:.2f}",
                     f"{100 * ten:.2f}", f"{100 * pos_all:.1f}", f"{100 * ten_all:.1f}",
                     ok))  # fmt: skip
    rows.sort(key=lambda r: r[0])
    lines += ["", "## Candidates (cheapest first)", "",
              "Errors over the span where the reference is converged (0.65-0.94 s for the line, "
              "0-0.95 s for the tension), then over the whole cast as issue 5 defines them (the "
              "reference itself is uncertain by several cm and its tension spikes by ~1 N after "
              "0.95 s: see above).", "",
              "| settings | nodes | steps | wall (s) | real-time factor | position error "
              "0.65-0.94 s (cm) | tension error 0-0.95 s (% of peak) | position error "
              "0.65-1.13 s (cm) | tension error 0-1.13 s (%) | meets 2 cm and 5 % (to 0.95 s) |",
              "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    lines += [f"| {' | '.join(map(str, r[1:-1]))} | {'yes' if r[-1] else 'no'} |" for r in rows]
    met = [r for r in rows if r[-1]]
    lines.append("")
    if met:
        best = met[0]
        lines.append(f"Cheapest setting meeting 2 cm and 5 % up to 0.95 s: {best[1]}, real-time "
                     f"factor {best[5]} (target >= 3).")  # fmt: skip
    else:
        lines.append("No candidate meets 2 cm and 5 % up to 0.95 s.")
    text = "\n".join(lines) + "\n"
    print(text)
    _common.write(args.out, "Accuracy against cost (issue 5, target 1)", text)


if __name__ == "__main__":
    t0 = time.perf_counter()
    main()
    print(f"total {time.perf_counter() - t0:.0f} s")
