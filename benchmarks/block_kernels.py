"""The block solver's factorisation and solve, this checkout's against an earlier revision's,
timed in one process on the same step.

    .venv/bin/python benchmarks/block_kernels.py [--base REV] [--at 0.7] [--repeat 40]

Both revisions' ``_factorise`` and ``_solve`` (``flycast_ros/core/solvers/block.py``, the
earlier one read with ``git show``) are compiled here afresh, without numba's cache, so
neither runs a cached copy (docs/performance.md, What made it faster). Their inputs are the
Jacobian blocks of target 1's candidate on the step after ``--at`` s (Hermite-Simpson, 251
nodes). Each kernel is timed in batches of 100 calls, the two revisions alternating,
``--repeat`` batches each; the table gives the best batch's mean per call. It also checks
that both choose the same pivots and factors and how far their solutions differ. Writes
benchmarks/results/block_kernels.md.
"""

from __future__ import annotations

import argparse

import _common  # noqa: F401  (one core, before numpy)
import numpy as np  # noqa: E402

from flycast_ros.config.scenario import load_scenario  # noqa: E402
from flycast_ros.core.model import fly_condition, rod_tip_condition  # noqa: E402
from flycast_ros.core.solvers import block  # noqa: E402
from flycast_ros.core.solvers.common import cached_workspace  # noqa: E402

SOURCE = "flycast_ros/core/solvers/block.py"
KERNELS = ("_factorise", "_solve")
THIS = "this checkout"


def compiled_kernels(source: str) -> dict:
    """``_factorise`` and ``_solve`` of a block.py source text, compiled without the cache."""
    namespace = {"np": np, "_TIP": block._TIP, "_N": block._N}
    compiled = _common.compile_functions(source, KERNELS, namespace)
    return {name: compiled[name] for name in KERNELS}


def step_blocks(at: float):
    """Jacobian blocks A, B, end conditions C0, Cl, residuals R, r0, rl of the candidate's
    step after ``at`` s, at Newton's first guess."""
    scenario = load_scenario(_common.BENCHMARK, _common.CANDIDATE)
    sim, td, v_tip, guess = _common.step_after(scenario, at)
    model, solver = sim.model, sim.solver
    ws = cached_workspace(solver.workspace_type(), guess.shape[0])
    rates = (td.c, td.omega_const, td.alpha_const, td.accel_const)
    block._evaluate(True, guess, rates, model.section_arrays, ws.F, ws.J,
                    solver.discretisation.interval(model), ws.R, ws.A, ws.B, True)  # fmt: skip
    r0, c0 = rod_tip_condition(guess[0], v_tip)
    rl, cl = fly_condition(guess[-1], td.c, td.accel_const[-1], *model.fly_parameters)
    return ws.A.copy(), ws.B.copy(), c0, cl, ws.R.copy(), r0, rl


def bound(kernels: dict, A, B, c0, cl, R, r0, rl) -> tuple[dict, tuple, np.ndarray]:
    """One revision's kernels bound to the step's inputs and buffers of their own, run once:
    (the calls by kernel name, the factors, the solution z [nn, 6])."""
    nn = A.shape[0] + 1
    factors = (np.empty((nn - 1, 9, 12)), np.zeros((nn - 1, 6), dtype=np.int64),
               np.empty((6, 6)), np.zeros(6, dtype=np.int64))  # fmt: skip
    top, z = np.empty((nn - 1, 6)), np.empty((nn, 6))

    def factorise() -> int:
        return kernels["_factorise"](A, B, c0, cl, *factors)

    def solve() -> None:
        kernels["_solve"](R, r0, rl, *factors, top, z)

    if factorise() != 0:
        raise RuntimeError("the step's Jacobian is singular")
    solve()
    return {"_factorise": factorise, "_solve": solve}, factors, z


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="22be722")
    parser.add_argument("--at", type=float, default=0.7)
    parser.add_argument("--repeat", type=int, default=40)
    parser.add_argument("--out", default="block_kernels.md")
    args = parser.parse_args()
    base_source = _common.source_at(args.base, SOURCE)
    this_source = (_common.ROOT / SOURCE).read_text()
    revisions = {args.base: compiled_kernels(base_source), THIS: compiled_kernels(this_source)}
    inputs = step_blocks(args.at)
    nn = inputs[0].shape[0] + 1
    runs = {name: bound(kernels, *inputs) for name, kernels in revisions.items()}
    times = {name: {kernel: np.inf for kernel in KERNELS} for name in revisions}
    for _ in range(args.repeat):  # alternating: both see the same machine states
        for name, (calls, _, _) in runs.items():
            for kernel in KERNELS:
                batch = _common.mean_per_call(calls[kernel], 100)
                times[name][kernel] = min(times[name][kernel], batch)
    (_, base_factors, base_z), (_, factors, z) = runs[args.base], runs[THIS]
    same = all(np.array_equal(a, b) for a, b in zip(base_factors, factors, strict=True))
    difference = np.max(np.abs(base_z - z)) / np.max(np.abs(base_z))
    rows = []
    for kernel in KERNELS:
        before, now = times[args.base][kernel], times[THIS][kernel]
        rows.append(f"| `{kernel}` | {1e6 * before:.1f} | {1e6 * now:.1f} | {before / now:.2f} |")
    text = "\n".join([
        f"{_common.machine()}.",
        "",
        f"Target 1's candidate's step after {args.at} s ({nn} nodes); both revisions compiled "
        f"here without the cache; best of {args.repeat} batches of 100 calls, alternating "
        "(method: the script's docstring).",
        "",
        f"| kernel | {args.base} (us) | this checkout (us) | speed-up |",
        "|---|---|---|---|",
        *rows,
        "",
        f"Pivots and factors the same in both: {'yes' if same else 'no'}; the solutions differ "
        f"by at most {difference:.1e} of their largest entry.",
        "",
    ])  # fmt: skip
    print(text)
    _common.write(args.out, "Block kernels against an earlier revision (issue 5)", text)


if __name__ == "__main__":
    main()
