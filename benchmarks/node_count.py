"""What fewer points in s could give target 1 at most: the candidate's step cost against
its point count, on the candidate's own 0.4 ms steps.

    .venv/bin/python benchmarks/node_count.py [--ds 0.02 0.025 ...] [--repeat 3]
        [--out node_count.md]

Target 1's candidate (``_common.CANDIDATE``) is cast over the whole 1.13 s at each ``--ds``
(uniform meshes, Hermite-Simpson, generalised-alpha 0.5 on fixed 0.4 ms steps), ``--repeat``
rounds, the order of the ds reversed every other round so that a drift of the machine's
speed does not favour one end; each ds keeps its least wall time, with the time of that
cast spent inside the compiled Newton loop (``cost_breakdown.timed_cast``). The wall time a
step is fitted by least squares to a + b x points. The first ``--ds`` is the mesh the others
and the graded mesh below are set against (the candidate's own 0.02 by default).

Points count the midpoints (501 points are the 251 nodes of ``accuracy_cost.md`` at ds
0.02). The coarser meshes are not accurate (ds 0.04 and coarser are 9 cm or more off in
``accuracy_cost.md``). The table answers a question about cost alone: had a mesh of that many
points the candidate's accuracy (a mesh graded to follow the loop, say), how fast would the
package's step run it? The fixed cost a of a step bounds every such mesh: on 0.4 ms steps
no mesh runs faster than 0.4 ms / a.

How few points a graded mesh could do with is estimated from the reference of
``accuracy_cost.md`` (cached in out/accuracy_cost/; a fresh checkout casts it, about 2
minutes). Hermite-Simpson's error on an interval of length h goes as h^5 times the fifth
derivative of theta in s, so the mesh that makes it the same on every interval has a density
of points proportional to abs(kappa'''')^(1/5) (de Boor's equidistribution) and needs
L max(density) / integral(density) times fewer points than a uniform mesh of the same
largest error. kappa'''' is a Savitzky-Golay derivative of the reference's curvature
(:data:`SMOOTHING` points, degree 6), at each Figure 7 time up to 0.94 s: a mesh that moved
with the loop, remeshed at every step, would need that many points at that time.

Prints the tables and writes benchmarks/results/node_count.md.
"""

from __future__ import annotations

import argparse

import _common  # noqa: F401  (one core, before numpy)
import accuracy_cost as ac  # noqa: E402
import numpy as np  # noqa: E402
from cost_breakdown import timed_cast  # noqa: E402
from scipy.signal import savgol_filter  # noqa: E402

from flycast_ros.config.scenario import build_simulator, load_scenario  # noqa: E402
from flycast_ros.core.cast import CastResult, run_cast  # noqa: E402

TARGET_FACTOR = 3.0  # issue 5, target 1
SMOOTHING = 41  # points of the reference's curvature in a derivative's window: 5 cm


def least_casts(ds_values: list[float], repeat: int) -> dict[float, tuple[CastResult, float]]:
    """For each ds (m), the least-wall cast of ``repeat`` and its time (s) inside the Newton
    loop; the ds alternate forwards and backwards round by round."""
    best: dict[float, tuple[CastResult, float]] = {}
    for round_ in range(repeat):
        for ds in ds_values if round_ % 2 == 0 else ds_values[::-1]:
            scenario = load_scenario(_common.BENCHMARK, {**_common.CANDIDATE, "solver.ds": ds})
            cast, in_newton = timed_cast(scenario)
            if ds not in best or cast.wall_time < best[ds][0].wall_time:
                best[ds] = (cast, in_newton)
    return best


def uniform_over_graded(ref: dict, t: float) -> tuple[float, float]:
    """For the reference's line at time ``t`` (s): how many times fewer points a mesh
    equidistributing Hermite-Simpson's error needs than a uniform one of the same largest
    error, and the line's largest curvature (1/m)."""
    i = int(np.argmin(np.abs(ref["t"] - t)))
    s, kappa = ref["s"], ref["curvature"][i]
    kappa4 = savgol_filter(kappa, SMOOTHING, 6, deriv=4, delta=s[1] - s[0])
    density = np.abs(kappa4) ** 0.2
    ratio = density.max() * (s[-1] - s[0]) / np.trapezoid(density, s)
    return float(ratio), float(np.abs(kappa).max())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ds", type=float, nargs="+",
                        default=[0.02, 0.025, 0.03, 0.04, 0.05, 0.0625, 0.1])  # fmt: skip
    parser.add_argument("--repeat", type=int, default=3, help="casts per ds (least wall)")
    parser.add_argument("--out", default="node_count.md")
    args = parser.parse_args()
    scenario = load_scenario(_common.BENCHMARK, _common.CANDIDATE)
    run_cast(build_simulator(scenario), scenario.rod_tip, 0.01, 0.01)  # load the kernels
    best = least_casts(args.ds, args.repeat)
    duration = scenario.duration
    base_cast = best[args.ds[0]][0]
    base = base_cast.wall_time
    rows, points, per_step = [], [], []
    for ds in args.ds:
        cast, in_newton = best[ds]
        steps, nn = cast.step_t.size, cast.s.size
        its, facts = int(cast.step_iterations.sum()), int(cast.step_factorizations.sum())
        us = 1e6 / steps
        points.append(nn)
        per_step.append(cast.wall_time * us)
        rows.append(
            f"| {ds:g} | {nn} | {steps} | {its} ({its / steps:.2f}) | {facts} "
            f"({facts / steps:.3f}) | {cast.wall_time:.3f} | {duration / cast.wall_time:.2f} | "
            f"{cast.wall_time * us:.0f} | {in_newton * us:.0f} | "
            f"{(cast.wall_time - in_newton) * us:.0f} | {base / cast.wall_time:.2f} |"
        )
    slope, fixed = np.polyfit(points, per_step, 1)
    steps0 = base_cast.step_t.size
    needed = 1e6 * duration / (TARGET_FACTOR * steps0)
    ref = ac.run(ac.REFERENCE_LADDER[-1])
    graded = []
    for t in (t for t in ac.FIG7_TIMES if t <= ac.CONVERGED_UNTIL):
        ratio, kappa_max = uniform_over_graded(ref, t)
        cost = fixed + slope * points[0] / ratio
        graded.append(f"| {t:g} | {kappa_max:.0f} | {ratio:.2f} | {points[0] / ratio:.0f} | "
                      f"{cost:.0f} | {per_step[0] / cost:.2f} |")  # fmt: skip
    text = "\n".join([
        f"{_common.machine()}.",
        "",
        f"Target 1's candidate ({_common.CANDIDATE}) at each ds, the whole {duration:g} s cast, "
        f"least wall of {args.repeat} (method: the script's docstring).",
        "",
        "| ds (m) | points | steps | iterations (a step) | factorisations (a step) | wall (s) "
        "| real-time factor | us a step | inside the Newton loop (us a step) | around it "
        f"(us a step) | speed against ds {args.ds[0]:g} |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"- least-squares fit of the wall time a step: {fixed:.0f} us + {slope:.2f} us a point",
        f"- {TARGET_FACTOR:g}x real time on the candidate's {steps0} steps is "
        f"{needed:.0f} us a step; the fit's fixed part alone allows at most "
        f"{1e6 * duration / (steps0 * fixed):.2f}x, whatever the mesh",
        "",
        f"A mesh graded to the reference's line (method: the docstring), against the uniform "
        f"{points[0]} points of ds {args.ds[0]:g}; its step's cost from the fit:",
        "",
        "| time (s) | largest curvature (1/m) | uniform / graded points | graded points "
        f"| us a step (fit) | speed against ds {args.ds[0]:g} |",
        "|---|---|---|---|---|---|",
        *graded,
        "",
    ])  # fmt: skip
    print(text)
    _common.write(args.out, "Target 1's step cost against the point count (issue 5)", text)


if __name__ == "__main__":
    main()
