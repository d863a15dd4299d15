"""The turnover under each time scheme: failed Newton attempts, peak rod-tip tension, fly
position (issue 5: why the default rho_infinity is 0.5; why the turnover's peak is not an
answer).

    .venv/bin/python benchmarks/turnover.py [--out FILE]

Method
------
Each row of :data:`RUNS` runs a cast (:data:`CASTS`: the peers' cast, msg_configs/peers_cast.yaml,
to 1.2 s, whose snap at 0.8-0.9 s is sharp; the benchmark cast to 1.13 s) with
Hermite-Simpson at ds 2 cm on fixed steps. A step whose Newton iteration fails is retried
at half the step (:class:`~flycast_ros.core.simulation.Simulator`); the script counts those
failed attempts (the accepted steps' retries; a step still failing after six halvings
ends the run, and the row says where), and prints the accepted steps, the peak
rod-tip tension of the accepted steps and when it came, and the fly's position at
:data:`T_FLY`. Wall time is printed for scale only.
"""

from __future__ import annotations

import argparse

import _common
import numpy as np

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.cast import run_cast
from flycast_ros.core.simulation import SolverFailure

CASTS = {
    "peers": (_common.ROOT / "msg_configs" / "peers_cast.yaml", 1.2),
    "benchmark": (_common.BENCHMARK, 1.13),
}
T_FLY = 0.8  # s

_alpha = _common.generalized_alpha

_BDF2 = {"solver.time_scheme": "bdf2"}
RUNS = (
    [("peers", _alpha(rho), dt) for rho in (0.5, 0.6) for dt in (4e-4, 2e-4, 1e-4)]
    + [("peers", _BDF2, dt) for dt in (4e-4, 2e-4, 1e-4)]
    + [("benchmark", _alpha(rho), 4e-4) for rho in (0.5, 0.6, 0.7, 0.8)]
)


def describe(settings: dict) -> str:
    """The scheme in words."""
    if settings["solver.time_scheme"] == "bdf2":
        return "BDF2"
    return f"generalised-alpha {settings['solver.rho_infinity']}"


def row(cast: str, scheme: dict, dt: float) -> str:
    """One markdown row of the table."""
    path, duration = CASTS[cast]
    settings = {"solver.ds": 0.02, "solver.discretisation": "hermite_simpson",
                "schedule.type": "fixed", "schedule.dt": dt, **scheme}  # fmt: skip
    scenario = load_scenario(path, settings)
    try:
        result = run_cast(build_simulator(scenario), scenario.rod_tip, duration, 0.01)
    except SolverFailure as exc:
        line = f"| {cast} | {describe(scheme)} | {1e3 * dt:g} | failed: {exc} |"
        print(line, flush=True)
        return line
    k = int(np.argmax(result.step_tip_tension))
    i = int(np.argmin(np.abs(result.t - T_FLY)))
    cells = (cast, describe(scheme), f"{1e3 * dt:g}", int(round(duration / dt)),
             result.step_t.size, int(result.step_retries.sum()),
             f"{result.step_tip_tension[k]:.2f} at {result.step_t[k]:.4f}",
             f"({result.x[i][-1]:.3f}, {result.z[i][-1]:.3f})",
             f"{result.wall_time:.1f}")  # fmt: skip
    line = "| " + " | ".join(map(str, cells)) + " |"
    print(line, flush=True)
    return line


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="turnover.md")
    args = parser.parse_args()
    lines = [f"{_common.machine()}.", "",
             "Hermite-Simpson, ds 0.02 m, fixed steps (halved on a failed Newton iteration).", "",
             "| cast | scheme | dt (ms) | nominal steps | accepted steps | failed attempts | "
             "peak rod-tip tension (N) at (s) | fly at 0.8 s (m) | wall (s) |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    lines += [row(*spec) for spec in RUNS]
    text = "\n".join(lines) + "\n"
    print(text)
    _common.write(args.out, "The turnover under each time scheme", text)


if __name__ == "__main__":
    main()
