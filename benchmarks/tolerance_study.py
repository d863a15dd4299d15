"""Newton iterations per step against the stopping tolerance De (66), and what it costs the line.

    .venv/bin/python benchmarks/tolerance_study.py [--ds 0.0033] [--tolerances 1e-6 1e-4 0.05]

Runs the benchmark cast once per tolerance (the first is the reference), and reports the
distribution of Newton iterations per accepted step, the steps, retries and wall time, and
the largest distance between each line and the reference's at the frames t = 0.65..1.03 s
(nodes matched by arc length: both runs use the same grid), plus the largest difference in
rod-tip tension over those frames. Writes benchmarks/results/tolerance_study.md.
"""

from __future__ import annotations

import argparse  # noqa: E402

import _common  # noqa: F401  (one core, before numpy)
import numpy as np  # noqa: E402

from flycast_ros.config.scenario import build_simulator, load_scenario  # noqa: E402
from flycast_ros.core.cast import run_cast  # noqa: E402
from flycast_ros.core.simulation import SolverFailure  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ds", type=float, default=0.0033)
    parser.add_argument("--tolerances", type=float, nargs="+", default=[1e-6, 1e-4, 0.05])
    parser.add_argument("--window", type=float, nargs=2, default=[0.65, 1.03])
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        help="extra scenario override key=value (YAML value)")  # fmt: skip
    args = parser.parse_args()
    import yaml

    extra = {k: yaml.safe_load(v) for k, _, v in (o.partition("=") for o in args.overrides)}
    runs, solver = {}, {}
    for tol in args.tolerances:
        scenario = load_scenario(
            _common.BENCHMARK, {"solver.ds": args.ds, "solver.tolerance": tol, **extra}
        )
        sim = build_simulator(scenario)
        try:
            res = run_cast(
                sim, scenario.rod_tip, scenario.duration, scenario.get("output.interval")
            )
        except SolverFailure as exc:
            print(f"tolerance {tol}: failed ({exc})")
            continue
        runs[tol] = res
        solver = scenario.values["solver"]
        print(f"tolerance {tol}: {res.step_t.size} steps, {int(res.step_iterations.sum())} "
              f"iterations, wall {res.wall_time:.2f} s", flush=True)  # fmt: skip
    ref_tol = args.tolerances[0]
    ref = runs[ref_tol]
    window = (ref.t >= args.window[0] - 1e-9) & (ref.t <= args.window[1] + 1e-9)
    max_it = max(int(r.step_iterations.max()) for r in runs.values())
    head = " | ".join(str(k) for k in range(1, max_it + 1))
    lines = [
        f"Benchmark cast, {solver['method']} solver, {solver['discretisation']} in s, ds = "
        f"{args.ds} m ({ref.s.size} points), scenario schedule"
        f"{'; ' + ', '.join(f'{k}={v}' for k, v in extra.items()) if extra else ''}. "
        f"{_common.machine()}.",
        "",
        f"Line difference: the largest distance between a run's nodes and the reference's "
        f"(De = {ref_tol}) at equal arc length, over the frames t = {args.window[0]}.."
        f"{args.window[1]} s; tension difference: the largest |T_tip - T_tip,ref| over the "
        "same frames, relative to the reference's peak rod-tip tension.",
        "",
        "| De | steps | retries | iterations | mean it./step | factorisations | wall (s) "
        f"| max line difference (m) | max tip-tension difference (% of peak) | {head} |",
        "|---|---|---|---|---|---|---|---|---|" + "---|" * max_it,
    ]
    peak = float(np.max(ref.step_tip_tension))
    for tol, res in runs.items():
        its = res.step_iterations.astype(int)
        hist = np.bincount(its, minlength=max_it + 1)[1:]
        if res.t.shape == ref.t.shape and np.allclose(res.t, ref.t):
            d = np.hypot(res.x - ref.x, res.z - ref.z)[window]
            tip = np.abs(res.tension[:, 0] - ref.tension[:, 0])[window]
            dline, dten = f"{float(d.max()):.3e}", f"{100 * float(tip.max()) / peak:.3f}"
        else:
            dline = dten = "n/a"
        lines.append(
            f"| {tol:g} | {res.step_t.size} | {int(res.step_retries.sum())} | {int(its.sum())} | "
            f"{its.mean():.2f} | {int(res.step_factorizations.sum())} | {res.wall_time:.2f} | "
            f"{dline} | {dten} | " + " | ".join(str(int(h)) for h in hist) + " |"
        )
    lines += ["", "(Columns 1.. give the number of accepted steps that took that many "
              "Newton iterations.)"]  # fmt: skip
    table = "\n".join(lines) + "\n"
    print(table)
    _common.write("tolerance_study.md", "Newton tolerance: iterations and line shape", table)


if __name__ == "__main__":
    main()
