"""Probe (answered in docs/performance.md, Target 4): does waiting between input batches
slow the live stepping? No ROS, one process, the default preset on the benchmark stroke.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/idle_bursts.py

A LineStepper is fed the stroke's 500 Hz samples 4 ms at a time, as the node's worker is
(INPUT_TICKS batches a publish period), each batch when its time has come in real time:
sleeping until then, or busy-waiting; then the same batches back to back; then the offline
cast of the same samples. Prints simulated s per s of stepping (the node's definition).
"""

import logging
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from flycast_ros.core import configure_numba

configure_numba()
from flycast_ros.config.scenario import build_simulator, load_scenario  # noqa: E402
from flycast_ros.core.offline import run_cast  # noqa: E402
from flycast_ros.live.stepping import LineStepper, warmed_up  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
PRESET = {"solver.discretisation": "hermite_simpson", "solver.ds": 0.05,
          "solver.time_scheme": "generalized_alpha", "solver.rho_infinity": 0.3,
          "schedule.type": "live", "schedule.dt_fine": 0.001, "schedule.dt_coarse": 0.005}
BATCH = 2  # samples of 2 ms a batch
scenario = load_scenario(REPO / "msg_configs" / "benchmark.yaml", overrides=PRESET)
t = np.arange(0.0, 1.13, 0.002)
samples = np.array([(1000.0 + ti, *scenario.rod_tip.velocity(ti)) for ti in t])
csv = Path(tempfile.mkdtemp()) / "samples.csv"
np.savetxt(csv, np.c_[t, samples[:, 1:]], delimiter=",", header="t,vx,vz", comments="")
offline_scenario = load_scenario(REPO / "msg_configs" / "benchmark.yaml", overrides={
    **PRESET, "rod_tip.type": "samples", "rod_tip.csv": str(csv)})
warmed_up(build_simulator(scenario))


def fed(wait: str) -> float:
    """Simulated s per s of stepping, batches fed with ``wait``: sleep, spin or none."""
    stepper = LineStepper(build_simulator(scenario), 30.0, 20000, logging.getLogger())
    t0 = time.perf_counter()
    for k in range(0, len(samples), BATCH):
        due = t0 + (k + BATCH) * 0.002
        while wait != "none" and time.perf_counter() < due:
            if wait == "sleep":
                time.sleep(max(due - time.perf_counter(), 0.0))
        stepper.add_samples(samples[k:k + BATCH])
        stepper.set_target(samples[min(k + BATCH, len(samples)) - 1, 0])
        stepper.advance(math.inf)
    return stepper.totals.simulated / stepper.totals.compute


def offline() -> float:
    result = run_cast(build_simulator(offline_scenario), offline_scenario.rod_tip, 1.128, 0.01)
    return 1.128 / result.wall_time


for rnd in range(3):
    print(f"round {rnd}: sleeping {fed('sleep'):.2f}x, busy-waiting {fed('spin'):.2f}x, "
          f"back to back {fed('none'):.2f}x, offline {offline():.2f}x real time", flush=True)
