"""LLVM's loop vectoriser on and off: the kernels and the candidate cast, loaded from numba's cache.

    .venv/bin/python benchmarks/loop_vectorizer.py [--rounds 6] [--fresh-rounds 2]

A cached kernel's object holds its own copy of every kernel it calls, optimised a second
time with it; a process that loads the caller before the callee runs that copy. For each
setting of ``NUMBA_LOOP_VECTORIZE`` this fills a temporary cache, then, in new processes
that load from it: times the factorisation inside the cached ``_evaluate_and_factorise``
(the copy) against ``_evaluate`` and ``_factorise`` called one after the other (the
originals, loaded after it), at one state of the candidate cast; and times the candidate
cast to 0.95 s, alternating the settings run by run. ``--fresh-rounds`` adds runs that
compile everything afresh (about 40 s each) for comparison.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import _common

SETTINGS = {"on": "1", "off": "0"}
CAST_END = 0.95  # s: the span where the reference is converged (accuracy_cost.md)

_CHILD = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
import _common
import numpy as np
from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.cast import run_cast
from flycast_ros.core.model import fly_condition, rod_tip_condition
from flycast_ros.core.solvers import block
from flycast_ros.core.solvers.common import cached_workspace

what, end = sys.argv[2], float(sys.argv[3])
scenario = load_scenario(_common.BENCHMARK, {**_common.CANDIDATE, "duration": end})
sim = build_simulator(scenario)
if what == "cast":
    run_cast(sim, scenario.rod_tip, 0.05, 0.01)  # loads every kernel
    walls = []
    for _ in range(2):
        sim = build_simulator(scenario)
        t0 = time.perf_counter()
        run_cast(sim, scenario.rod_tip, end, 0.01)
        walls.append(time.perf_counter() - t0)
    print(json.dumps({"wall": min(walls)}))
    sys.exit()
sim.advance_to(0.3, scenario.rod_tip)
ws = cached_workspace(sim.solver.workspace_type(), sim.y.shape[0])
td, v_tip, y, _, _ = sim.step_inputs(scenario.rod_tip, 4e-4)
rates = (td.c, td.omega_const, td.alpha_const, td.accel_const)
m = sim.model
h = sim.solver.discretisation.interval(m)
args = (True, y, rates, m.section_arrays, v_tip, m.fly_parameters, ws.F, ws.J, h, ws.R, ws.A,
        ws.B, ws.W, ws.piv, ws.final, ws.final_piv)


def combined():
    block._evaluate_and_factorise(*args)


def evaluate():
    block._evaluate(True, y, rates, m.section_arrays, ws.F, ws.J, h, ws.R, ws.A, ws.B, True)


def separate():
    evaluate()
    _, c0 = rod_tip_condition(y[0], v_tip)
    _, cl = fly_condition(y[-1], rates[0], rates[3][-1], *m.fly_parameters)
    block._factorise(ws.A, ws.B, c0, cl, ws.W, ws.piv, ws.final, ws.final_piv)


def best_us(f, n=400, repeats=5):
    f()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            f()
        out.append((time.perf_counter() - t0) / n * 1e6)
    return min(out)


combined()  # the caller first: its copies of the callees are the ones it runs
times = {k: best_us(f) for k, f in (("combined", combined), ("separate", separate),
                                   ("evaluate", evaluate))}
print(json.dumps(times))
"""


def child(what: str, setting: str, cache: str | None) -> dict:
    """Run the child script in a new process with the vectoriser ``setting`` and ``cache``
    (None: a new empty folder, so everything compiles), on this tree's package."""
    env = dict(os.environ, NUMBA_LOOP_VECTORIZE=setting, PYTHONPATH=str(_common.ROOT))
    with tempfile.TemporaryDirectory() as empty:
        env["NUMBA_CACHE_DIR"] = cache or empty
        out = subprocess.run(
            [sys.executable, "-c", _CHILD, str(Path(__file__).parent), what, str(CAST_END)],
            cwd=_common.ROOT, env=env, capture_output=True, text=True, check=True,
        )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--fresh-rounds", type=int, default=2)
    parser.add_argument("--out", default="loop_vectorizer.md")
    args = parser.parse_args()
    configs = [(name, setting, cached) for cached in (True, False) for name, setting in
               SETTINGS.items()]  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        caches = {name: str(Path(tmp) / name) for name in SETTINGS}
        for name, setting in SETTINGS.items():
            child("kernels", setting, caches[name])  # fills the cache
        kernels: dict[str, list[dict]] = {name: [] for name in SETTINGS}
        casts: dict[tuple[str, bool], list[float]] = {(c[0], c[2]): [] for c in configs}
        for r in range(args.rounds):
            order = [c for c in configs if c[2] or r < args.fresh_rounds]
            order = order if r % 2 == 0 else order[::-1]  # ABBA
            for name, setting, cached in order:
                if cached:
                    kernels[name].append(child("kernels", setting, caches[name]))
                wall = child("cast", setting, caches[name] if cached else None)["wall"]
                casts[name, cached].append(wall)
            print(f"round {r + 1}: " + ", ".join(
                f"{n} {'cached' if c else 'afresh'} {w[-1]:.3f} s" for (n, c), w in casts.items()
                if len(w) == r + 1), flush=True)  # fmt: skip
    base = casts["on", True]

    def paired(runs: list[float]) -> float:
        """Median over the rounds of the run's wall over the same round's 'on, cached'."""
        return statistics.median(w / b for w, b in zip(runs, base, strict=False))

    lines = [
        _common.machine() + ".",
        "",
        f"Candidate settings ({_common.CANDIDATE}). The Jacobian evaluated and factorised at "
        "t = 0.3 s of the cast, best of 5 x 400 calls in each round's process, medians over "
        "the rounds (us): by the cached `_evaluate_and_factorise`, loaded first (it runs its "
        "own copies of the kernels it calls), and by the cached `_evaluate` and `_factorise` "
        "called one after the other from Python (the originals); `_evaluate` alone for scale.",
        "",
        "| loop vectoriser | the caller's copies (us) | the originals (us) | difference (us) "
        "| `_evaluate` alone (us) |",
        "|---|---|---|---|---|",
    ]
    for name in SETTINGS:
        med = {k: statistics.median(d[k] for d in kernels[name]) for k in kernels[name][0]}
        lines.append(
            f"| {name} | {med['combined']:.0f} | {med['separate']:.0f} "
            f"| {med['combined'] - med['separate']:.0f} | {med['evaluate']:.0f} |"
        )
    lines += [
        "",
        f"The candidate cast to {CAST_END} s: wall, best of two in a process, with the kernels "
        f"loaded from the cache or compiled afresh; every round runs each setting once, in "
        f"alternating order (ABBA), {args.rounds} rounds, the first {args.fresh_rounds} with "
        "fresh compiles too. The machine's speed drifts between rounds, so the ratios are "
        "taken within each round (to the same round's 'on, cached'), then their median:",
        "",
        "| loop vectoriser | kernels | median of the round ratios | median wall (s) "
        "| every run (s) |",
        "|---|---|---|---|---|",
    ]
    for (name, cached), runs in casts.items():
        if runs:
            lines.append(
                f"| {name} | {'cached' if cached else 'compiled afresh'} | {paired(runs):.3f} "
                f"| {statistics.median(runs):.3f} | {', '.join(f'{w:.3f}' for w in runs)} |"
            )
    text = "\n".join(lines) + "\n"
    print(text)
    _common.write(args.out, "LLVM's loop vectoriser and numba's cache (issue 5)", text)


if __name__ == "__main__":
    main()
