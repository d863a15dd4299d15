"""What a mesh that moves with the loop gives target 1: the candidate cast on graded grids
remeshed as it runs, its error and its work against the uniform candidate's.

    .venv/bin/python benchmarks/moving_mesh.py [--repeat 3] [--every 10] [--out moving_mesh.md]

The meshes are Hermite-Simpson grids (``flycast_ros.core.line.grid_on``) built from
:data:`BASE` equal base intervals of the 5 m line, each split into 1, 2 or 4 (0.079, 0.040
and 0.0198 m; the finest 0.8 % finer than the candidate's 0.02 m). Following the loop, a
base interval is split in 4 where the line's largest curvature within :data:`MARGIN` of it
exceeds :data:`KAPPA_FINE`, in 2 where it exceeds :data:`KAPPA_MEDIUM`, neighbours kept
within a factor 2. Every ``--every`` steps the simulator's state is carried onto the mesh
designed from its current curvature (``Simulator.regrid``: every per-point quantity
interpolated by the local cubic through four old points; points the meshes share keep
their values). A design names the mesh
by phase: uniform 0.04 m intervals up to ``coarse_until``, uniform 0.0198 m up to
``move_from``, the moving mesh after it.

Each design casts the whole 1.13 s, ``--repeat`` rounds with the designs' order reversed
every other round, the least wall kept; the regrids are inside the wall time. Errors as
``accuracy_cost.py``'s against its reference (cached in out/accuracy_cost/; a fresh checkout
casts it, about 2 minutes): the line's largest distance at the Figure 7 times up to 0.94 s
(each frame interpolated on the reference's s) and the rod-tip tension's RMS error up to
0.95 s. Newton work counts points x (iterations + 2.36 factorisations), a fresh Jacobian
costing 3.36 chord iterations (``cost_breakdown.md``'s 142.5 against 42.4 us).

Prints the table and writes benchmarks/results/moving_mesh.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import _common  # noqa: F401  (one core, before numpy)
import accuracy_cost as ac  # noqa: E402
import numpy as np  # noqa: E402

from flycast_ros.config.scenario import build_simulator, load_scenario  # noqa: E402
from flycast_ros.core.line import grid_on  # noqa: E402
from flycast_ros.core.model import F1, KAPPA  # noqa: E402
from flycast_ros.core.simulation import Simulator  # noqa: E402

BASE = 63  # base intervals of the 5 m line: 0.079 m, split in 2 or 4
KAPPA_MEDIUM, KAPPA_FINE = 2.0, 8.0  # 1/m: the curvature that splits a base interval in 2, 4
MARGIN = 0.15  # m: how far from a base interval its curvature is looked at
FRESH_JACOBIAN = 142.5 / 42.4  # chord iterations that a fresh Jacobian's iteration costs
DESIGNS = {
    "uniform 0.02 m (the candidate, no regrid)": None,
    "uniform 0.0198 m (the fine level, no regrid)": {"move_from": 99.0},
    "moving from 0.65 s": {"move_from": 0.65},
    "moving from 0.55 s": {"move_from": 0.55},
    "moving over the whole cast": {"move_from": 0.0},
    "0.04 m to 0.3 s, then 0.0198 m": {"coarse_until": 0.3, "move_from": 99.0},
    "0.04 m to 0.3 s, moving from 0.65 s": {"coarse_until": 0.3, "move_from": 0.65},
    "0.04 m to 0.45 s, moving from 0.65 s": {"coarse_until": 0.45, "move_from": 0.65},
}


def splits(s: np.ndarray, kappa: np.ndarray, length: float, design: dict, t: float) -> np.ndarray:
    """How many intervals each base interval [BASE] is split into at time ``t`` (s), from
    the curvature kappa [nn] (1/m) at the points s [nn] (m)."""
    if t < design.get("coarse_until", 0.0) - 1e-12:
        return np.full(BASE, 2)  # 126 intervals of 0.040 m
    if t < design["move_from"] - 1e-12:
        return np.full(BASE, 4)
    edges = np.linspace(0.0, length, BASE + 1)
    order = np.argsort(s)
    curvature = np.abs(kappa[order])
    lo = np.searchsorted(s[order], edges[:-1] - MARGIN)
    hi = np.searchsorted(s[order], edges[1:] + MARGIN, side="right")
    # each window's largest: reduceat over the pairs (lo, hi), a sentinel after the end
    peak = np.maximum.reduceat(np.append(curvature, 0.0), np.ravel([lo, hi], "F"))[::2]
    n = np.where(peak > KAPPA_FINE, 4, np.where(peak > KAPPA_MEDIUM, 2, 1))
    for _ in range(2):  # grading: no interval more than twice its neighbour's length
        neighbours = np.maximum(np.r_[n[1:], 1], np.r_[1, n[:-1]])
        n = np.maximum(n, neighbours // 2)
    return n


def mesh(n: np.ndarray, length: float) -> np.ndarray:
    """Hermite-Simpson points [2 nodes - 1] (m) of the base intervals split ``n`` [BASE] ways."""
    base = np.repeat(np.arange(BASE), n)  # the base interval of every new interval
    first = np.cumsum(n) - n  # the index of each base interval's first new interval
    fraction = (np.arange(base.size) - first[base]) / n[base]
    nodes = np.append(length * (base + fraction) / BASE, length)
    points = np.empty(2 * nodes.size - 1)
    points[0::2], points[1::2] = nodes, 0.5 * (nodes[1:] + nodes[:-1])
    return points


def remesh(sim: Simulator, scenario, design: dict) -> None:
    """Carry the simulator onto the design's mesh for its current state, if it differs."""
    grid = sim.model.grid
    points = mesh(splits(grid.s, sim.y[:, KAPPA], grid.length, design, sim.time), grid.length)
    if points.shape == grid.s.shape and np.array_equal(points, grid.s):
        return
    new = grid_on(scenario.sections, grid.length, points, sim.model.material, 2)
    sim.regrid(dataclasses.replace(sim.model, grid=new))


def cast(design: dict | None, every: int) -> dict:
    """The candidate cast under ``design`` (None: the package's uniform run): wall (s), the
    frames at the Figure 7 times to 0.94 s, every step's rod-tip tension, the counts."""
    scenario = load_scenario(_common.BENCHMARK, _common.CANDIDATE)
    sim, rod_tip = build_simulator(scenario), scenario.rod_tip
    if design is not None:
        remesh(sim, scenario, design)
    frames = [t for t in ac.FIG7_TIMES if t <= ac.CONVERGED_UNTIL]
    rest_tension = float(sim.y[0, F1])
    t_steps, tension, points, its, facts, frame = [], [], [], [], [], {}
    wall0 = time.perf_counter()
    for stop in [*frames, scenario.duration]:
        while sim.time < stop - 1e-12:
            report = sim.step(rod_tip, stop)
            t_steps.append(report.t)
            tension.append(sim.y[0, F1])
            points.append(sim.model.n_nodes)
            its.append(report.iterations)
            facts.append(report.factorizations)
            if design is not None and len(t_steps) % every == 0:
                remesh(sim, scenario, design)
        if stop in frames:
            snap = sim.snapshot()
            frame[stop] = (snap.s, snap.x, snap.z)
    wall = time.perf_counter() - wall0
    return {"wall": wall, "frames": frame, "step_t": np.array(t_steps),
            "step_tip_tension": np.array(tension), "tension": np.array([[rest_tension]]),
            "points": np.array(points), "iterations": np.array(its),
            "factorizations": np.array(facts)}  # fmt: skip


def position_error(run_: dict, ref: dict) -> float:
    """Largest distance (m) from the reference's line over the recorded frames, each frame
    on its own points (interpolated on the reference's s)."""
    worst = 0.0
    for t, (s, x, z) in run_["frames"].items():
        k = int(np.argmin(np.abs(ref["t"] - t)))
        gap = np.hypot(np.interp(ref["s"], s, x) - ref["x"][k],
                       np.interp(ref["s"], s, z) - ref["z"][k])  # fmt: skip
        worst = max(worst, float(gap.max()))
    return worst


def work(run_: dict, until: float = np.inf) -> float:
    """Newton work (point-iterations) of the steps ending by ``until`` s (docstring)."""
    keep = run_["step_t"] <= until + 1e-12
    weighted = run_["iterations"] + (FRESH_JACOBIAN - 1.0) * run_["factorizations"]
    return float(np.sum((run_["points"] * weighted)[keep]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="casts per design (least wall)")
    parser.add_argument("--every", type=int, default=10, help="steps between regrids")
    parser.add_argument("--out", default="moving_mesh.md")
    args = parser.parse_args()
    ladder = [ac.run(settings) for settings in ac.REFERENCE_LADDER]
    ref = ladder[-1]
    own_position, own_tension = ac.reference_uncertainty(ladder)
    cast({"move_from": 0.0}, args.every)  # load the kernels for every point count's types
    names = list(DESIGNS)
    best: dict[str, dict] = {}
    for round_ in range(args.repeat):
        for name in names if round_ % 2 == 0 else names[::-1]:
            run_ = cast(DESIGNS[name], args.every)
            if name not in best or run_["wall"] < best[name]["wall"]:
                best[name] = run_
    base = best[names[0]]
    span = ac.CONVERGED_UNTIL
    rows = []
    for name in names:
        run_ = best[name]
        early = run_["step_t"] <= span + 1e-12
        rows.append(
            f"| {name} | {100 * position_error(run_, ref):.2f} | "
            f"{100 * ac.tension_error(run_, ref, span):.3f} | "
            f"{run_['points'][early].mean():.0f} | {run_['points'].mean():.0f} | "
            f"{run_['iterations'].sum()} | {run_['factorizations'].sum()} | "
            f"{work(base, span) / work(run_, span):.2f} | {work(base) / work(run_):.2f} | "
            f"{run_['wall']:.3f} | {base['wall'] / run_['wall']:.2f} |"
        )
    text = "\n".join([
        f"{_common.machine()}.",
        "",
        f"Target 1's candidate ({_common.CANDIDATE}), the whole {ac.DURATION:g} s cast, on "
        f"meshes by design (method: the script's docstring; base intervals {BASE}, split where "
        f"the curvature within {MARGIN:g} m exceeds {KAPPA_MEDIUM:g} and {KAPPA_FINE:g} 1/m; "
        f"regrid every {args.every} steps), least wall of {args.repeat}, alternating.",
        "",
        f"| design | position error to {span:g} s (cm) | tension error to "
        f"{span:g} s (%) | mean points to {span:g} s | mean points, whole cast "
        f"| iterations | factorisations | less Newton work than the candidate to {span:g} s "
        f"| the same, whole cast | wall (s) | speed against the candidate |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"The reference's own error ({100 * own_position:.2f} cm, {100 * own_tension:.3f} %) "
        "is to be added before a comparison with 2 cm and 5 %.",
        "",
    ])  # fmt: skip
    print(text)
    _common.write(args.out, "A mesh that moves with the loop (issue 5, target 1)", text)


if __name__ == "__main__":
    main()
