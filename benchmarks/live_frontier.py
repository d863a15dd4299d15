"""Probe (answered in docs/performance.md, Answered questions): how far from the converged
preset are finer live presets, and how fast? Offline, the benchmark stroke's 500 Hz samples
(as node_e2e's offline casts), the live schedule; best of two runs each.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/live_frontier.py
"""

import tempfile
from pathlib import Path

import numpy as np

from flycast_ros.core import configure_numba

configure_numba()
from flycast_ros.analysis.distance import largest_distance  # noqa: E402
from flycast_ros.config.scenario import build_simulator, load_scenario  # noqa: E402
from flycast_ros.core.offline import run_cast  # noqa: E402
from flycast_ros.live.stepping import warmed_up  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SPAN = (0.65, 0.94)  # s: where the converged reference holds
scenario = load_scenario(REPO / "msg_configs" / "benchmark.yaml")
t = np.arange(0.0, 1.13, 0.002)
csv = Path(tempfile.mkdtemp()) / "samples.csv"
np.savetxt(csv, np.c_[t, [scenario.rod_tip.velocity(ti) for ti in t]], delimiter=",",
           header="t,vx,vz", comments="")  # fmt: skip
BASE = {"solver.discretisation": "hermite_simpson", "solver.time_scheme": "generalized_alpha",
        "schedule.type": "live", "schedule.dt_coarse": 0.005, "rod_tip.type": "samples",
        "rod_tip.csv": str(csv)}  # fmt: skip
DURATION = 1.128  # s: the samples' span


def cast(ds: float, dt_fine: float, rho: float, interval: float, repeat: int = 2):
    """The fastest of ``repeat`` casts and its speed (x real time)."""
    sc = load_scenario(REPO / "msg_configs" / "benchmark.yaml", overrides={
        **BASE, "solver.ds": ds, "schedule.dt_fine": dt_fine, "solver.rho_infinity": rho})
    warmed_up(build_simulator(sc))
    best = min((run_cast(build_simulator(sc), sc.rod_tip, DURATION, interval)
                for _ in range(repeat)), key=lambda r: r.wall_time)  # fmt: skip
    return best, DURATION / best.wall_time


ref, _ = cast(0.02, 0.0004, 0.5, 0.001, repeat=1)  # the converged preset
for ds, dt_fine, rho in [(0.05, 1e-3, 0.3), (0.04, 1e-3, 0.3), (0.05, 8e-4, 0.3),
                         (0.04, 8e-4, 0.3), (0.05, 1e-3, 0.5), (0.04, 1e-3, 0.5),
                         (0.05, 8e-4, 0.5), (0.03, 1e-3, 0.3), (0.05, 6.25e-4, 0.3),
                         (0.04, 6.25e-4, 0.3)]:  # fmt: skip
    r, speed = cast(ds, dt_fine, rho, 0.01)
    d, when = largest_distance(r.t, r.s, r.x, r.z, ref.t, ref.s, ref.x, ref.z, SPAN)
    print(f"ds {ds} dt_fine {dt_fine} rho_infinity {rho}: {100 * d:.1f} cm (at {when:.2f} s), "
          f"{speed:.2f}x real time, {r.step_t.size} steps", flush=True)
