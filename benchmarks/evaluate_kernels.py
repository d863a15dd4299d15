"""Hermite-Simpson's evaluation (residual, and with the Jacobian its blocks), this checkout's
against an earlier revision's, timed in one process on the same step.

    .venv/bin/python benchmarks/evaluate_kernels.py [--base REV] [--at 0.7] [--repeat 60]

``simpson_evaluate`` with what it calls (``rhs_nodes`` of ``flycast_ros/core/model.py``;
``simpson_midpoints``, ``simpson_system`` of ``flycast_ros/core/solvers/collocation.py``),
of both revisions (the earlier one read with ``git show``), compiled here afresh without
numba's cache. The inputs are target 1's candidate's step after ``--at`` s at Newton's first
guess (501 points). Each revision is timed in batches of 200 calls, the two alternating,
``--repeat`` batches each, without and with the Jacobian; the table gives the best batch's
and the median batch's mean per call. It also checks that both give the same points,
residual and blocks bit for bit. Writes benchmarks/results/evaluate_kernels.md.
"""

from __future__ import annotations

import argparse
from functools import partial

import _common  # noqa: F401  (one core, before numpy)
import numpy as np  # noqa: E402

from flycast_ros.config.scenario import load_scenario  # noqa: E402
from flycast_ros.core.solvers import collocation  # noqa: E402

SOURCES = {"flycast_ros/core/model.py": ("rhs_nodes",),
           "flycast_ros/core/solvers/collocation.py": ("simpson_midpoints", "simpson_system",
                                                       "simpson_evaluate")}  # fmt: skip
CONSTANTS = ("_N", "_PRODUCT_ENTRIES", "_PRODUCT_START", "_PRODUCT_INNER")
THIS = "this checkout"
BATCH = 200


def compiled_evaluate(read):
    """``simpson_evaluate`` and its callees from the sources ``read(path)`` returns, compiled
    without the cache (:func:`_common.compile_functions`), and whether they take the
    intervals' lengths as an array (graded grids) rather than one float (before 2026-12-21)."""
    namespace = {"np": np} | {name: getattr(collocation, name) for name in CONSTANTS}
    for path, names in SOURCES.items():
        _common.compile_functions(read(path), names, namespace)
    per_interval = "hj = h[j]" in read("flycast_ros/core/solvers/collocation.py")
    return namespace["simpson_evaluate"], per_interval


def bound(compiled: tuple, step: tuple):
    """:func:`compiled_evaluate`'s kernel bound to ``step`` (:func:`_common.step_after`'s) and
    buffers of its own: (the call, taking ``jacobian``; the buffers y, F, J, R, A, B it writes)."""
    evaluate, per_interval = compiled
    sim, td, _, guess = step
    y, nn = guess.copy(), (guess.shape[0] + 1) // 2
    out = (y, np.empty_like(y), np.zeros(y.shape + (6,)), np.empty((nn - 1, 6)),
           np.empty((nn - 1, 6, 6)), np.empty((nn - 1, 6, 6)))  # fmt: skip
    h = sim.solver.discretisation.interval(sim.model)
    h = h if per_interval else float(h[0])
    rates = (td.c, td.omega_const, td.alpha_const, td.accel_const)

    def call(jacobian: bool) -> None:
        evaluate(y, *rates, *sim.model.section_arrays, out[1], out[2], h, *out[3:], jacobian)

    return call, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="038b1f5")
    parser.add_argument("--at", type=float, default=0.7)
    parser.add_argument("--repeat", type=int, default=60)
    parser.add_argument("--out", default="evaluate_kernels.md")
    args = parser.parse_args()

    def this_source(path: str) -> str:
        return (_common.ROOT / path).read_text()

    step = _common.step_after(load_scenario(_common.BENCHMARK, _common.CANDIDATE), args.at)
    runs = {name: bound(compiled_evaluate(read), step)
            for name, read in ((args.base, partial(_common.source_at, args.base)),
                               (THIS, this_source))}  # fmt: skip
    for jacobian in (False, True):
        for call, _ in runs.values():
            call(jacobian)  # compiled before timing
    same = all(np.array_equal(a, b) for a, b in zip(*(out for _, out in runs.values()),
                                                    strict=True))  # fmt: skip
    times = {(name, jac): [] for name in runs for jac in (False, True)}
    for _ in range(args.repeat):  # alternating: both see the same machine states
        for jacobian in (False, True):
            for name, (call, _) in runs.items():
                times[name, jacobian].append(_common.mean_per_call(partial(call, jacobian),
                                                                   BATCH))  # fmt: skip
    rows = []
    for jacobian, label in ((False, "residual"), (True, "residual and Jacobian blocks")):
        before, now = (np.array(times[name, jacobian]) for name in runs)
        rows.append(f"| {label} | {1e6 * before.min():.1f} / {1e6 * np.median(before):.1f} | "
                    f"{1e6 * now.min():.1f} / {1e6 * np.median(now):.1f} | "
                    f"{before.min() / now.min():.2f} / "
                    f"{np.median(before / now):.2f} |")  # fmt: skip
    text = "\n".join([
        f"{_common.machine()}.",
        "",
        f"Target 1's candidate's step after {args.at} s "
        f"({runs[THIS][1][0].shape[0]} points, nodes and midpoints); both revisions compiled "
        f"here without the cache; {args.repeat} batches of {BATCH} calls each, alternating "
        "(method: the script's docstring). Times: the best batch / the median batch; "
        "speed-up: of the best batches / the median of the batch pairs' ratios.",
        "",
        f"| evaluation | {args.base} (us) | this checkout (us) | speed-up |",
        "|---|---|---|---|",
        *rows,
        "",
        f"Points, residual and blocks bit for bit the same in both: {'yes' if same else 'no'}.",
        "",
    ])  # fmt: skip
    print(text)
    _common.write(args.out, "Hermite-Simpson's evaluation against an earlier revision (issue 5)",
                  text)  # fmt: skip


if __name__ == "__main__":
    main()
