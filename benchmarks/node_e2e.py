"""flycast_node end to end: the benchmark bag in real time over DDS, rerun on.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/node_e2e.py [--params-file FILE]
        [--set NAME:=VALUE ...] [--duration SECONDS] [--json FILE] [--out NAME]

What it does
------------
0. offline, in this process, before the node starts: the node's settings on the bag's samples
   (its solver's speed alone) and the converged settings (the reference the published line
   is measured against, and a reading of the machine's state); once more the node's
   settings after the node has stopped (the machine's speed drifts);
1. isolates ROS as soak.py and the main job do (``main_job.isolate``: own domain id, by
   default 140-149, LOCALHOST discovery, ROS logs in a temporary folder), works out the
   node's settings from the parameters file and the ``--set`` overrides the way the node
   does (``flycast_ros.ros.params``), and starts ``flycast_node`` as its own process (found
   through the ament index) with them, the rerun sink ``rrd:<temporary folder>/cast.rrd``
   and ``diagnostics_period`` 0.2 s (the cast lasts 1.13 s: a few periods rather than one;
   a ``--set`` may change it);
2. once the node publishes its first line state, starts the driver, a child process of
   this script (``--drive``, its own process group): it reads the bag's rod-tip twists with
   flycast_play's reader (``--duration``: only the first SECONDS of them), waits for the
   node's subscription, and publishes each message as flycast_play does (its recorded
   bytes, header stamps unchanged, at its recorded time after the first), reading
   ``time.monotonic()`` just before each publish; it writes the (stamp, publish time) pairs
   to a file when done;
3. meanwhile this process listens as an independent subscriber (soak.py's listener:
   ``line/state``, ``line/rod_tip_force``, ``line/marker`` counted and checked for
   non-finite values, every ``/diagnostics`` period kept), reads ``time.monotonic()`` on the
   receipt of each ``line/state`` and keeps its DDS source timestamp (when the node
   published it), and samples the node's CPU time every 50 ms (and the solver worker's,
   its pid read from /diagnostics), keeping every line state;
4. after the bag, waits for the node to take in the last input (main_job's wait: the
   input time-out and a diagnostics period without lag), reads the node's VmRSS and VmHWM
   (``/proc/PID/status``) again, stops the node (SIGINT: it flushes the recording and
   prints its exit summary) and the driver by process group, and reads the recording back
   (``flycast_ros.viz.rerun_log.read_recording``).

Every wait has a deadline (``--timeout``). It prints a markdown table and, when the whole bag
was replayed, writes it to ``benchmarks/results/node_e2e.md`` (``--out``: another name there,
for a run with other settings); ``--json`` writes the numbers
(with every line state's lag). Exit status 0 when the node ran and exited cleanly, line
states of the cast arrived, none was non-finite and the recording reads back; 1 otherwise
(the reason on stderr). The targets are reported, not enforced: they depend on the machine
and its load.

Definitions
-----------
Accuracy: each line state received with a stamp 0.65-0.94 s after the first input (where
the converged reference holds), against the reference at the same time (interpolated
between its 1 ms frames), lines matched by arc length; the largest distance is reported.
Throughput: simulated s per s of stepping in the node's worker (/diagnostics) over the
diagnostics periods wholly inside the input (the cast, as the offline runs step it; after
the input the node goes on stepping a line that falls and chatters), over the same
settings' offline cast (the mean of the runs before and after; their spread is the drift).
Beside it, the share of those periods the worker spent stepping; the rest it waited for
input or traded commands and states with the node (docs/performance.md: a burst of steps
after a wait runs slower).

Clock: ``time.monotonic()`` (CLOCK_MONOTONIC, one clock for all processes of a Linux
machine), in the driver and in this process. DDS source timestamps are CLOCK_REALTIME; they
are moved onto the monotonic clock by the difference of the two clocks read at each receipt
(the realtime clock can be slewed against the monotonic one, so a difference read once
would drift over a run).

Lag: the node stamps every output with the input time its line state belongs to. For each
line state of the cast (stamp within the input's first and last stamp; each stamp counted
once, at its first receipt, so a state republished while the node waits for input does not
count again), lag = (time this process received the ``line/state``) - (time the driver
published the input sample of that stamp, interpolated linearly between the two samples
around it). It adds up the input's delivery to the node, its wait in the node's queue and
for the next tick, the step quantisation (the node steps only when input covers a whole
step), the stepping, the publishing and rerun logging of the tick, and the delivery to this
process; the part up to the node's publication (the state's source timestamp) is reported
apart.

Real-time factor over the cast: the node's cumulative ``simulated_total`` (it does not count
skipped input) over wall time across the diagnostics periods lying wholly inside the input
(periods whose start and end diagnostics this process received between the driver's first
and last publish), and the lowest ``real_time_factor`` of those periods. A node that keeps
pace measures 1 only to within the factor's resolution: it cannot run ahead of its input,
and at each end of the span its simulated time is off the wall clock by the driver's
lateness (the input it follows is late by as much), by the input that arrived since the
last tick (the node takes input once a tick, so up to one tick period of it) and by up to
one scheduled step (it takes whole steps only, so it trails its input by less than one).
The resolution is the driver's largest lateness plus one tick period plus the largest
scheduled step, over the span; the target counts as met when no input was skipped and the
factor is within it of 1. Any further lag of the node is not part of it: a node that falls
behind builds exactly that lag (the lag p99 and skipped input are the sharper signs of
falling behind).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path[:0] = [str(HERE), str(REPO / "scripts")]

import _common  # noqa: E402  (one core for numpy, also in the node: set before numpy)

DEFAULT_BAG = REPO / "bags" / "benchmark"
DEFAULT_PARAMS = REPO / "msg_configs" / "node.yaml"
TOPIC = "/rod_tip/twist"
DIAGNOSTICS_PERIOD = 0.2  # s
SAMPLE_PERIOD = 0.05  # s between readings of the node's CPU time
RTF_TARGET, LAG_P99, RSS_TARGET = 1.0, 0.050, 500e6  # -, s, bytes (node and worker)
DISTANCE_TARGET, DISTANCE_AIM, THROUGHPUT_TARGET = 0.15, 0.05, 0.9  # m, m, -
CONVERGED = {"solver.discretisation": "hermite_simpson", "solver.ds": 0.02,
             "solver.time_scheme": "generalized_alpha", "solver.rho_infinity": 0.5,
             "schedule.type": "fixed", "schedule.dt": 0.0004}  # fmt: skip
"""The converged settings (the scenario defaults, flycast_sim's): the reference cast."""
STAMP_SLACK = 1000  # ns: the node's float stamps round within this of the input's
SCHEDULE_KEYS = {  # the keys each schedule type reads, with their units
    "fixed": {"dt": "s"},
    "paper": {"dt_coarse": "s", "dt_fine": "s", "a": "1/s", "tau": "s"},
    "adaptive": {"dt_coarse": "s", "dt_fine": "s", "theta_tolerance": "rad",
                 "velocity_tolerance": "m/s", "max_tip_dv": "m/s"},
    "live": {"dt_fine": "s", "dt_coarse": "s", "quiet_tip_speed": "m/s",
             "quiet_turn_rate": "rad/s", "quiet_time": "s"},
}  # fmt: skip


# ---------------------------------------------------------------------------- settings
from main_job import node_parameters  # noqa: E402  (the values the node starts with)


def describe_settings(params: dict[str, Any]) -> dict[str, Any]:
    """The solver and real-time settings the node runs with (validated as the node does)."""
    from main_job import JobError

    from flycast_ros.ros.params import ParameterError, load_node_scenario, validate_settings

    try:
        settings = validate_settings(params)
        scenario = load_node_scenario(settings)
    except ParameterError as exc:
        raise JobError(str(exc)) from exc
    schedule = scenario.get("schedule")
    return {
        "ds": float(scenario.get("solver.ds")), "method": scenario.get("solver.method"),
        "schedule": {"type": schedule["type"],
                     **{k: schedule[k] for k in SCHEDULE_KEYS[schedule["type"]]}},
        "publish_rate": settings.publish_rate, "step_budget": settings.step_budget,
        "max_lag": settings.max_lag, "rerun_rate": settings.rerun_rate,
        "diagnostics_period": settings.diagnostics_period,
    }  # fmt: skip


# ---------------------------------------------------------------------------- offline casts
ACCURACY_SPAN = (0.65, 0.94)  # s: where the converged reference holds (docs/validation.md)
REFERENCE_FRAME = 0.001  # s between the reference's frames (interpolated between them)


def bag_samples(bag_path: Path, work: Path) -> Path:
    """The bag's rod-tip twists as a samples CSV (t s since the first stamp, vx, vz m/s) for a
    scenario's ``rod_tip.type: samples``: the input the node simulates, offline."""
    import numpy as np
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import deserialize_message

    from flycast_ros.ros.play import load_bag

    rows = []
    for _, _, raw in load_bag(bag_path, [TOPIC]).records:
        msg = deserialize_message(raw, TwistStamped)
        rows.append((stamp_ns(msg), msg.twist.linear.x, msg.twist.linear.z))
    table = np.array(rows, dtype=float)
    table[:, 0] = (table[:, 0] - table[0, 0]) * 1e-9
    path = work / "bag_samples.csv"
    np.savetxt(path, table, delimiter=",", header="t,vx,vz", comments="")
    return path


def offline_cast(scenario_file: Path, overrides: dict[str, Any], samples: Path,
                 interval: float) -> Any:  # fmt: skip
    """The scenario with ``overrides``, driven by the samples, run offline in this process
    (its kernels loaded first: the wall time is the stepping's); the CastResult."""
    from flycast_ros.config.scenario import build_simulator, load_scenario
    from flycast_ros.core.offline import run_cast
    from flycast_ros.live.stepping import warmed_up

    scenario = load_scenario(scenario_file, overrides={
        **overrides, "rod_tip.type": "samples", "rod_tip.csv": str(samples)})  # fmt: skip
    duration = float(scenario.rod_tip.t[-1])
    warmed_up(build_simulator(scenario))
    return run_cast(build_simulator(scenario), scenario.rod_tip, duration, interval)


def distance_to_reference(states: list[tuple[float, Any]], ref: Any) -> list[tuple[float, float]]:
    """(t, largest distance m) of each line state (t s since the first input, its cloud
    array) in ACCURACY_SPAN from the reference cast at the same time: the lines matched by
    arc length, the reference interpolated linearly between its frames (REFERENCE_FRAME
    apart: at the loop's 2 cm radius and 30 m/s, a chord error of a * dt^2 / 8, 2 mm)."""
    from flycast_ros.analysis.distance import line_distance, reference_at

    out = []
    for t, arr in states:
        if not ACCURACY_SPAN[0] - 1e-9 <= t <= ACCURACY_SPAN[1] + 1e-9:
            continue
        rx, rz = reference_at(ref.t, ref.x, ref.z, t)
        out.append((t, line_distance(arr["s"], arr["x"], arr["z"], ref.s, rx, rz)))
    return out


def node_overrides(params: dict[str, Any]) -> dict[str, Any]:
    """The scenario overrides the node's parameters make (``scenario.*``)."""
    return {k[len("scenario."):]: v for k, v in params.items() if k.startswith("scenario.")}


# ---------------------------------------------------------------------------- the driver
def stamp_ns(msg: Any) -> int:
    """The header stamp of ``msg`` in integer ns (exact, unlike float seconds near 1.8e9)."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def drive(bag_path: Path, duration: float | None, out: Path, wait: float) -> int:
    """The driver child: publish the bag (its first ``duration`` s) in real time, as
    flycast_play does; write the stamps (ns), publish and due times (monotonic s) to
    ``out`` (.npz)."""
    import numpy as np
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from soak import wait_for_subscriber

    from flycast_ros.ros.play import SETTLE, PlayError, load_bag

    try:
        records = load_bag(bag_path, [TOPIC]).records
    except PlayError as exc:
        print(f"driver: {exc}", file=sys.stderr, flush=True)
        return 1
    t0 = records[0][0]
    if duration is not None:
        records = [r for r in records if r[0] - t0 <= duration * 1e9]
    stamps = np.array(
        [stamp_ns(deserialize_message(raw, TwistStamped)) for _, _, raw in records], np.int64
    )
    rclpy.init()
    node = rclpy.create_node("flycast_e2e_driver")
    try:
        pub = node.create_publisher(  # flycast_play's QoS
            TwistStamped, TOPIC, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        )
        if not wait_for_subscriber(pub, wait, "driver", SETTLE):
            return 1
        wall0 = time.monotonic()
        due = wall0 + np.array([(ts - t0) * 1e-9 for ts, _, _ in records])
        sent = np.empty(len(records))
        for k, (_, _, raw) in enumerate(records):
            while (now := time.monotonic()) < due[k]:
                time.sleep(min(due[k] - now, 0.05))
            sent[k] = time.monotonic()
            pub.publish(raw)
        np.savez(out, stamp_ns=stamps, sent=sent, due=due)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# ---------------------------------------------------------------------------- the run
def memory(pid: int) -> tuple[int, int] | None:
    """(VmRSS, VmHWM) of process ``pid`` in bytes: resident now and at its peak; None when
    the process is gone."""
    try:
        lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError:
        return None
    kib = dict(ln.split()[:2] for ln in lines if ln.startswith(("VmRSS:", "VmHWM:")))
    return int(kib["VmRSS:"]) * 1024, int(kib["VmHWM:"]) * 1024


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--bag", type=Path, default=DEFAULT_BAG, help="rosbag2 of rod-tip twists")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="replay only the bag's first SECONDS (then no results file)",
    )
    p.add_argument(
        "--params-file",
        type=Path,
        default=DEFAULT_PARAMS,
        help=f"node parameters YAML (default {DEFAULT_PARAMS.relative_to(REPO)})",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME:=VALUE",
        help="node parameter override, e.g. scenario.solver.ds:=0.02 (repeatable)",
    )
    p.add_argument("--domain-id", type=int, default=140 + os.getpid() % 10)
    p.add_argument("--timeout", type=float, default=90.0, help="s for the whole run")
    p.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    p.add_argument("--out", default="node_e2e.md", help="results file in benchmarks/results/")
    p.add_argument("--drive", type=Path, default=None, help=argparse.SUPPRESS)
    return p.parse_args(argv)


def run(args: argparse.Namespace, work: Path) -> dict[str, Any]:
    """Steps 1-4 of the module docstring; returns the numbers."""
    import numpy as np
    from main_job import JobError, stop_all
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import PointCloud2
    from soak import cpu_seconds, load_average, make_listener, node_command

    from flycast_ros.ros.messages import cloud_to_array
    from flycast_ros.ros.params import resolve_scenario_file
    from flycast_ros.viz.rerun_log import read_recording

    deadline = time.monotonic() + args.timeout
    rrd = work / "cast.rrd"
    sets = [f"rerun_sink:=rrd:{rrd}", f"diagnostics_period:={DIAGNOSTICS_PERIOD}", *args.set]
    settings = describe_settings(node_parameters(args.params_file, sets))
    node_cmd = node_command(args.params_file, sets)
    node_log_path, times_path = work / "node.log", work / "input_times.npz"
    node_log, drive_log = node_log_path.open("w"), (work / "driver.log").open("w")
    listener = make_listener(args.domain_id)
    # (receipt time, stamp ns, source time ns, CLOCK_REALTIME - CLOCK_MONOTONIC ns then)
    received: list[tuple[float, int, int, int]] = []
    clouds: list[tuple[int, Any]] = []  # (stamp ns, the state's cloud array)

    def on_state(msg: Any, info: dict[str, int]) -> None:
        received.append((time.monotonic(), stamp_ns(msg), info["source_timestamp"],
                         time.time_ns() - time.monotonic_ns()))  # fmt: skip
        clouds.append((stamp_ns(msg), cloud_to_array(msg)))

    listener.node.create_subscription(
        PointCloud2, "/line/state", on_state,
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
    )  # fmt: skip
    # offline, before the node starts: the node's own settings (its solver's speed alone,
    # on this machine now) and the converged settings (the reference, and the machine's state)
    params = node_parameters(args.params_file, sets)
    scenario_file = resolve_scenario_file(str(params.get("scenario_file", "")))
    samples = bag_samples(args.bag, work)
    own = [offline_cast(scenario_file, node_overrides(params), samples, 0.01)]
    converged = offline_cast(scenario_file, CONVERGED, samples, REFERENCE_FRAME)
    node = subprocess.Popen(node_cmd, stdout=node_log, stderr=node_log, start_new_session=True)
    driver, wall_popen = None, time.monotonic()
    try:
        listener.spin_until(lambda: listener.states > 0 or node.poll() is not None, deadline,
                            "the node's first line state")  # fmt: skip
        if node.poll() is not None:
            raise JobError(f"flycast_node exited with status {node.returncode}")
        startup, mem_start = time.monotonic() - wall_popen, memory(node.pid)
        if mem_start is None:
            raise JobError("flycast_node is gone after its first line state")
        listener.spin_until(lambda: bool(listener.diagnostics), deadline,
                            "the node's first diagnostics")  # fmt: skip
        worker = int(listener.diagnostics["simulation"].get("worker_pid", -1))
        worker_start = memory(worker) if worker > 0 else (0, 0)
        loads = [load_average()]
        driver_cmd = [sys.executable, str(Path(__file__).resolve()), "--drive", str(times_path),
                      "--bag", str(args.bag), "--timeout",
                      str(max(deadline - time.monotonic() - 5.0, 1.0))]  # fmt: skip
        if args.duration is not None:
            driver_cmd += ["--duration", str(args.duration)]
        driver = subprocess.Popen(driver_cmd, stdout=drive_log, stderr=drive_log,
                                  start_new_session=True)  # fmt: skip
        cpu: list[tuple[float, float]] = []  # (time, node CPU s)
        worker_cpu: list[tuple[float, float | None]] = []  # (time, worker CPU s)
        while driver.poll() is None:
            if time.monotonic() > deadline:
                raise JobError("timed out waiting for the driver")
            if node.poll() is not None:
                raise JobError(f"flycast_node exited with status {node.returncode} mid-run")
            listener.executor.spin_once(timeout_sec=0.01)
            if not cpu or time.monotonic() >= cpu[-1][0] + SAMPLE_PERIOD:
                cpu.append((time.monotonic(), cpu_seconds(node.pid)))
                worker_cpu.append((time.monotonic(),
                                   cpu_seconds(worker) if worker > 0 else None))  # fmt: skip
        if driver.returncode != 0:
            raise JobError(f"the driver exited with status {driver.returncode}")
        listener.wait_caught_up(deadline, "the node to take in the last input")
        mem_end = memory(node.pid)
        if mem_end is None:
            raise JobError("flycast_node is gone before it was stopped")
        worker_end = (memory(worker) or (0, 0)) if worker > 0 else (0, 0)
        loads.append(load_average())
    finally:
        node_status = stop_all(node, driver, listener, node_log, drive_log)
    own.append(offline_cast(scenario_file, node_overrides(params), samples, 0.01))
    try:
        frames = len(read_recording(rrd).get("cast/line", {}).get("sim_time", []))
        recording_error = ""
    except Exception as exc:  # noqa: BLE001 - whatever rerun raises: the recording is bad
        frames, recording_error = 0, f"{type(exc).__name__}: {exc}"
    inputs = dict(np.load(times_path))
    log_text = node_log_path.read_text(errors="replace")
    s = summarise(inputs, received, listener, cpu, log_text)
    s["worker_cpu_share"] = summarise_cpu(worker_cpu, inputs["sent"])
    first = int(inputs["stamp_ns"][0])
    distances = distance_to_reference([((ns - first) * 1e-9, arr) for ns, arr in clouds],
                                      converged)  # fmt: skip
    offline_speed = [float(c.t[-1]) / c.wall_time for c in own]
    s.update({
        "distance_series": [(round(t, 6), round(d, 5)) for t, d in distances],
        "distance_max": max((d for _, d in distances), default=None),
        "offline_speed": offline_speed,
        "converged_offline_speed": float(converged.t[-1]) / converged.wall_time,
        # against the mean of the runs before and after: the machine's speed drifts
        "throughput_ratio": (s["cast_solver_speed"] / float(np.mean(offline_speed))
                             if s["cast_solver_speed"] else None),
        "worker_pid": worker, "worker_rss_start": worker_start[0],
        "worker_hwm_start": worker_start[1], "worker_rss_end": worker_end[0],
        "worker_hwm_end": worker_end[1],
    })  # fmt: skip
    s.update({
        "bag": str(args.bag), "duration_option": args.duration, "settings": settings,
        "params_file": str(args.params_file), "set": args.set, "domain_id": args.domain_id,
        "node_startup_seconds": round(startup, 2), "load_average": loads,
        "rss_start": mem_start[0], "hwm_start": mem_start[1],
        "rss_end": mem_end[0], "hwm_end": mem_end[1],
        "recording_frames": frames, "recording_error": recording_error,
        "node_exit_status": node_status,
        "node_traceback": "Traceback" in log_text,
    })  # fmt: skip
    return s


def spread(x: Any) -> dict[str, float]:
    """p50, p95, p99, max and min of the values ``x`` (NaN when there are none)."""
    import numpy as np

    if not len(x):
        return dict.fromkeys(("p50", "p95", "p99", "max", "min"), math.nan)
    p50, p95, p99 = np.percentile(x, [50, 95, 99])
    return {"p50": float(p50), "p95": float(p95), "p99": float(p99),
            "max": float(np.max(x)), "min": float(np.min(x))}  # fmt: skip


def summarise_cpu(cpu: list[tuple[float, float | None]], sent: Any) -> float | None:
    """A process's CPU share (of one core) over the input's span, from (time, CPU s) samples."""
    cast_cpu = [(w, c) for w, c in cpu if sent[0] <= w <= sent[-1] and c is not None]
    if len(cast_cpu) < 2:
        return None
    return (cast_cpu[-1][1] - cast_cpu[0][1]) / (cast_cpu[-1][0] - cast_cpu[0][0])


def summarise(inputs: dict[str, Any], received: list[tuple[float, int, int, int]],
              listener: Any, cpu: list[tuple[float, float]],
              log_text: str) -> dict[str, Any]:  # fmt: skip
    """Lag, real-time factor, counts and CPU share from what was sent (``inputs``: the
    driver's file) and received (``received``: line/state receipts, each with CLOCK_REALTIME
    - CLOCK_MONOTONIC at receipt, to place the DDS source timestamps (realtime) on the
    monotonic clock; ``listener``: soak.py's)."""
    import numpy as np

    input_ns, sent, due = inputs["stamp_ns"], inputs["sent"], inputs["due"]
    first, last = int(input_ns[0]), int(input_ns[-1])

    def rel(x: Any) -> Any:
        """s since the first input stamp, of stamps in ns."""
        return (x - first) * 1e-9

    wall = np.array([r[0] for r in received])
    ns = np.array([r[1] for r in received], dtype=np.int64)
    source = np.array([r[2] - r[3] for r in received], dtype=np.int64)  # on CLOCK_MONOTONIC
    in_cast = (ns >= first - STAMP_SLACK) & (ns <= last + STAMP_SLACK)
    stamps, index = np.unique(ns[in_cast], return_index=True)  # first receipt of each stamp
    input_sent = np.interp(rel(stamps), rel(input_ns), sent)
    lag = wall[in_cast][index] - input_sent
    published = source[in_cast][index] * 1e-9 - input_sent

    sim, inp = listener.diagnostics["simulation"], listener.diagnostics["input"]
    # diagnostics periods wholly inside the input: [previous receipt, receipt] within it
    history = [(w, d["simulation"]) for w, d, _ in listener.history]
    inside = [k for k in range(1, len(history))
              if history[k - 1][0] >= sent[0] and history[k][0] <= sent[-1]]  # fmt: skip
    rtf = inside_wall = rtf_min = cast_speed = stepping_share = None
    if inside:
        (w0, d0), (w1, d1) = history[inside[0] - 1], history[inside[-1]]
        inside_wall = w1 - w0
        simulated = float(d1["simulated_total"]) - float(d0["simulated_total"])
        rtf = simulated / inside_wall
        rtf_min = min(float(history[k][1]["real_time_factor"]) for k in inside)
        # the solver's own speed over the same periods: the cast, as the offline runs step it
        stepping = float(d1["compute_total"]) - float(d0["compute_total"])
        cast_speed = simulated / stepping if stepping > 0 else None
        stepping_share = stepping / inside_wall  # the rest: waiting, trading with the node
    node_lag = [float(d["lag"]) for w, d in history if sent[0] < w <= sent[-1]]
    cpu_share = summarise_cpu(cpu, sent)
    m = re.search(r"skipped ([\d.]+) s of input, .*?(\d+) solver failures, (\d+) resets",
                  log_text)  # fmt: skip
    exit_summary = next((ln.strip() for ln in log_text.splitlines()
                         if "received " in ln and " resets" in ln), "")  # fmt: skip
    frames_logged, compute = int(sim["frames_recorded"]), float(sim["compute_total"])
    return {
        "input_messages": int(input_ns.size), "input_seconds": rel(last),
        "driver_wall": float(sent[-1] - sent[0]),
        "driver_max_late": float(np.max(sent - due)),
        "input_received": int(inp["received"]), "input_accepted": int(inp["accepted"]),
        "states_published": int(sim["published"]), "states_received": len(received),
        "states_of_cast": int(stamps.size),
        "lag": spread(lag), "lag_at_publication": spread(published),
        "lag_series": np.round(np.column_stack([rel(stamps), lag, published]), 6).tolist(),
        "node_lag_max": max(node_lag) if node_lag else None,
        "real_time_factor": rtf, "real_time_factor_min_period": rtf_min,
        "periods_inside": len(inside), "periods_inside_seconds": inside_wall,
        "skips": int(sim["skips"]), "skipped_input_seconds": float(sim["skipped_input"]),
        "solver_failures": int(sim["solver_failures"]), "resets": int(sim["resets"]),
        "exit_skipped_seconds": float(m[1]) if m else None,
        "exit_solver_failures": int(m[2]) if m else None,
        "exit_resets": int(m[3]) if m else None,
        "non_finite_received": sum(listener.bad.values()),
        "line_points": int(sim["points"]),
        "solver_speed": float(sim["simulated_total"]) / compute if compute else None,
        "cast_solver_speed": cast_speed, "cast_stepping_share": stepping_share,
        "recording_ms_per_frame": (1e3 * float(sim["recording_total"]) / frames_logged
                                   if frames_logged else None),
        "node_cpu_share": cpu_share, "node_exit_summary": exit_summary,
    }  # fmt: skip


# ---------------------------------------------------------------------------- reporting
def _num(x: float | None, fmt: str) -> str:
    """``x`` formatted, "n/a" when it could not be measured."""
    return "n/a" if x is None else format(x, fmt)


def _pct(share: float | None) -> str:
    """A share as a whole percentage, "n/a" when it could not be measured."""
    return _num(None if share is None else 100 * share, ".0f")


def _ms(seconds: float) -> str:
    """s as ms with one decimal."""
    return f"{1e3 * seconds:.1f}"


def rtf_resolution(s: dict[str, Any]) -> float | None:
    """How far from 1 the real-time factor of a node that keeps pace can read (module
    docstring): the driver's largest lateness, one tick period and the largest scheduled
    step, over the span of the periods inside the input; None without such a span."""
    span, st = s["periods_inside_seconds"], s["settings"]
    if not span:
        return None
    step = st["schedule"].get("dt", st["schedule"].get("dt_coarse", 0.0))
    return (s["driver_max_late"] + 1.0 / st["publish_rate"] + step) / span


def table(s: dict[str, Any]) -> str:
    """The markdown table of the run: quantity, measured, target, met."""
    st, mib, lag, pub = s["settings"], 2**20, s["lag"], s["lag_at_publication"]
    units = SCHEDULE_KEYS[st["schedule"]["type"]]
    schedule = ", ".join(f"{k} {st['schedule'][k]:g} {unit}" for k, unit in units.items())
    rtf = s["real_time_factor"]
    hwm = max(s["hwm_start"], s["hwm_end"]) + max(s["worker_hwm_start"], s["worker_hwm_end"])
    rss0, rss1 = s["rss_start"] + s["worker_rss_start"], s["rss_end"] + s["worker_rss_end"]
    dist = s["distance_max"]
    resolution = rtf_resolution(s)
    if rtf is None or resolution is None:
        rtf_met = "n/a (no diagnostics period inside the input)"
    elif s["skips"]:
        rtf_met = (f"no ({s['skipped_input_seconds']:.3f} s of input skipped;"
                   f" factor {rtf:.3f})")  # fmt: skip
    elif rtf >= RTF_TARGET:
        rtf_met = "yes"
    elif rtf + resolution >= RTF_TARGET:
        rtf_met = (f"yes: within the resolution, {100 * resolution:.1f} %, of 1 (no input"
                   " skipped)")  # fmt: skip
    else:
        rtf_met = (f"no, by {100 * (RTF_TARGET - rtf):.1f} % (resolution"
                   f" {100 * resolution:.1f} %; no input skipped)")  # fmt: skip
    lag_met = "n/a" if math.isnan(lag["p99"]) else ("yes" if lag["p99"] <= LAG_P99 else "no")
    rows = [
        ("input", f"{Path(s['bag']).name}: {s['input_messages']} TwistStamped,"
                  f" {s['input_seconds']:.3f} s, published in {s['driver_wall']:.3f} s (at most"
                  f" {_ms(s['driver_max_late'])} ms behind schedule); the node received"
                  f" {s['input_received']}, accepted {s['input_accepted']}", "", ""),
        ("settings", f"ds {st['ds']:g} m ({s['line_points']} points), {st['method']} solver,"
                     f" {st['schedule']['type']} schedule ({schedule}); publish_rate"
                     f" {st['publish_rate']:g} Hz, step_budget {st['step_budget']:g}, max_lag"
                     f" {st['max_lag']:g} s; rerun to .rrd at {st['rerun_rate']:g} Hz;"
                     f" diagnostics every {st['diagnostics_period']:g} s", "", ""),
        ("**real-time factor** over the cast (/diagnostics: simulated s / wall s over the"
         " periods wholly inside the input); lowest period",
         f"**{_num(rtf, '.3f')}** over {s['periods_inside']} periods"
         f" ({_num(s['periods_inside_seconds'], '.2f')} s); lowest"
         f" {_num(s['real_time_factor_min_period'], '.3f')}; solver alone"
         f" {_num(s['solver_speed'], '.2f')}x real time", f">= {RTF_TARGET:g}", rtf_met),
        ("**lag behind the input**: receipt of line/state here - publication of the input"
         " sample of its stamp by the driver (interpolated); clock time.monotonic() ="
         " CLOCK_MONOTONIC, shared by the processes",
         f"p50 {_ms(lag['p50'])}, p95 {_ms(lag['p95'])}, **p99 {_ms(lag['p99'])}**, max"
         f" {_ms(lag['max'])} ms (min {_ms(lag['min'])} ms; {s['states_of_cast']} line states)",
         f"p99 <= {1e3 * LAG_P99:.0f} ms", lag_met),
        ("of which until the node published the line state (its DDS source timestamp,"
         " CLOCK_REALTIME moved to CLOCK_MONOTONIC)",
         f"p50 {_ms(pub['p50'])}, p95 {_ms(pub['p95'])}, p99 {_ms(pub['p99'])}, max"
         f" {_ms(pub['max'])} ms", "", ""),
        ("node's own lag (/diagnostics: newest input stamp - simulated input time)",
         f"at most {_num(None if s['node_lag_max'] is None else 1e3 * s['node_lag_max'], '.1f')}"
         " ms at the diagnostics instants", "", ""),
        ("input skipped (overload policy; /diagnostics / exit summary)",
         f"{s['skips']} skips, {s['skipped_input_seconds']:.3f} s /"
         f" {_num(s['exit_skipped_seconds'], '.3f')} s", "", ""),
        ("solver failures; resets (/diagnostics / exit summary)",
         f"{s['solver_failures']} / {s['exit_solver_failures']};"
         f" {s['resets']} / {s['exit_resets']}", "", ""),
        ("line states", f"{s['states_published']} published since start-up,"
                        f" {s['states_received']} received ({s['states_of_cast']} distinct"
                        f" stamps in the cast); non-finite values received"
                        f" {s['non_finite_received']}", "", ""),
        ("**published line against the converged cast**: the largest distance, lines matched"
         " by arc length, of every line state received with a stamp in 0.65-0.94 s after the"
         " first input, from the converged settings' cast of the bag's samples offline",
         f"**{_num(None if dist is None else 100 * dist, '.1f')} cm** over"
         f" {len(s['distance_series'])} states",
         f"<= {100 * DISTANCE_TARGET:.0f} cm (aim {100 * DISTANCE_AIM:.0f} cm)",
         "n/a" if dist is None else ("yes" if dist <= DISTANCE_TARGET else "no")),
        ("**solver throughput in the node / offline**: simulated s per s of stepping, in the"
         " node's worker over the diagnostics periods inside the input (/diagnostics), over"
         " the same settings' offline cast of the same input in this process (the mean of a"
         " run before and one after the node; their spread is the machine's drift)",
         f"**{_num(s['throughput_ratio'], '.3f')}** (node {_num(s['cast_solver_speed'], '.2f')}x"
         f" in the cast, stepping {_pct(s['cast_stepping_share'])} % of it;"
         f" {_num(s['solver_speed'], '.2f')}x over the whole run;"
         f" offline {', '.join(f'{v:.2f}x' for v in s['offline_speed'])} real time)",
         f">= {THROUGHPUT_TARGET:g}", "n/a" if s["throughput_ratio"] is None else
         ("yes" if s["throughput_ratio"] >= THROUGHPUT_TARGET else "no")),
        ("machine state: the converged settings offline, this run",
         f"{s['converged_offline_speed']:.2f}x real time", "", ""),
        ("**node and worker memory** (VmRSS; peak VmHWM of the two, added)",
         f"{rss0 / mib:.1f} MiB at start, {rss1 / mib:.1f} MiB at end (worker"
         f" {s['worker_rss_end'] / mib:.1f} MiB); peak **{hwm / mib:.1f} MiB**",
         f"RSS <= {RSS_TARGET / 1e6:.0f} MB ({RSS_TARGET / mib:.0f} MiB)",
         "yes" if hwm <= RSS_TARGET else "no"),
        ("node and worker CPU during the cast; machine load",
         f"node {_pct(s['node_cpu_share'])} %, worker {_pct(s['worker_cpu_share'])}"
         f" % of one core; 1-min load average {' -> '.join(s['load_average'])} ({os.cpu_count()}"
         " CPUs)", "", ""),
        ("rerun recording", f"{s['recording_frames']} line frames read back;"
                            f" {_num(s['recording_ms_per_frame'], '.2f')} ms per frame in the"
                            " node", "", ""),
        ("node start-up; exit", f"{s['node_startup_seconds']:.1f} s to the first line state;"
                                f" exit status {s['node_exit_status']},"
                                f" {'a' if s['node_traceback'] else 'no'} traceback", "", ""),
    ]  # fmt: skip
    lines = ["| quantity | measured | target | met |", "| --- | --- | --- | --- |"]
    lines += [f"| {' | '.join(row)} |" for row in rows]
    return "\n".join(lines)


def check(s: dict[str, Any]) -> list[str]:
    """What went wrong (empty: all well); the targets are not checked."""
    problems = []
    if s["states_of_cast"] == 0:
        problems.append("no line state of the cast received")
    if s["non_finite_received"]:
        problems.append(f"{s['non_finite_received']} non-finite values received")
    if s["recording_frames"] == 0:
        problems.append(f"the rerun recording holds no line frame {s['recording_error']}")
    if s["node_exit_status"] != 0 or s["node_traceback"]:
        problems.append(f"the node exited with status {s['node_exit_status']}"
                        f"{' and a traceback' if s['node_traceback'] else ''}")  # fmt: skip
    return problems


def code_version() -> str:
    """The commit the node's code is at, and whether flycast_ros/ has uncommitted changes
    (the node runs from the work tree, so they are what was measured)."""

    def git(*cmd: str) -> str:
        return subprocess.run(["git", "-C", str(REPO), *cmd], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()  # fmt: skip

    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--", "flycast_ros")
    except (OSError, subprocess.SubprocessError):
        return "code version unknown"
    return f"commit {head}" + (" with uncommitted changes under flycast_ros/" if dirty else "")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.drive is not None:
        return drive(args.bag, args.duration, args.drive, args.timeout)

    from main_job import JobError, isolate
    from soak import finish

    log_dir = isolate(args.domain_id)
    work = Path(tempfile.mkdtemp(prefix="flycast_node_e2e_"))
    command = "benchmarks/node_e2e.py " + " ".join(argv if argv is not None else sys.argv[1:])
    try:
        s = run(args, work)
    except (JobError, OSError) as exc:
        print(f"node_e2e: error: {exc} (logs in {work}, ROS logs in {log_dir})", file=sys.stderr)
        return 1
    text = table(s)
    print(text)
    if args.duration is None:
        _common.write(
            args.out, "flycast_node end to end: the benchmark bag in real time, rerun on",
            f"`{command.strip()}` on {_common.machine()}; {code_version()}; node parameters"
            f" {args.params_file.name}{' ' + ' '.join(args.set) if args.set else ''}."
            f" Method and definitions: the module docstring of benchmarks/node_e2e.py.\n\n"
            f"{text}\n\nNode exit summary: `{s['node_exit_summary']}`\n",
        )  # fmt: skip
    return finish("node_e2e", s, check(s), args.json, work, log_dir)


if __name__ == "__main__":
    sys.exit(main())
