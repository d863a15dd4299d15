"""flycast_node under bad input and faults (the cheap part of issue 6), in-process."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.parameter import Parameter
from test_ros_helpers import ros_context, spin_until
from test_ros_node import T0, cleanup, make, stamp, stream

from flycast_ros.core.simulation import SolverFailure
from flycast_ros.ros import messages


def record_samples(node) -> list[tuple[float, float, float]]:
    """Spy on the node's input buffer: every (t, vx, vz) offered to it, in order (the buffer
    itself forgets samples the simulation has passed)."""
    offered: list[tuple[float, float, float]] = []
    add = node.live.buffer.add

    def spy(t: float, vx: float, vz: float):
        offered.append((t, vx, vz))
        return add(t, vx, vz)

    node.live.buffer.add = spy
    return offered


def test_wrong_frame_dropped_when_input_frame_is_set() -> None:
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx, input_frame_id="world")
        try:
            rig.twist(T0, 1.0, frame="map")
            rig.twist(T0 + 0.01, 1.0, frame="world")
            assert spin_until(ex, lambda: node.live.counts["received"] == 2, 5.0)
            assert node.live.counts["wrong_frame"] == 1
            assert node.live.buffer.counters.accepted == 1
            assert node.live.buffer.newest_stamp == T0 + 0.01
        finally:
            cleanup(node, rig, ex)


def test_out_of_plane_component_flagged_and_not_simulated() -> None:
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx)
        offered = record_samples(node)
        try:
            rig.twist(T0, 1.0, vz=0.5, vy=4.0)  # mostly sideways: flagged
            rig.twist(T0 + 0.01, 2.0, vz=0.0, vy=0.1)  # small: not flagged
            assert spin_until(ex, lambda: node.live.counts["received"] == 2, 5.0)
            assert node.live.counts["out_of_plane"] == 1
            assert offered == [(T0, 1.0, 0.5), (T0 + 0.01, 2.0, 0.0)]  # in-plane parts
        finally:
            cleanup(node, rig, ex)


def test_axis_mapping_parameter() -> None:
    # cast along the frame's -y axis, z up: linear.y = -3 is forward at 3 m/s
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx, axis_forward="-y", axis_up="+z")
        offered = record_samples(node)
        try:
            rig.twist(T0, 0.0, vz=1.0, vy=-3.0)
            assert spin_until(ex, lambda: node.live.buffer.counters.accepted == 1, 5.0)
            assert offered == [(T0, 3.0, 1.0)]
            assert node.live.counts["out_of_plane"] == 0
        finally:
            cleanup(node, rig, ex)


def test_pose_input_is_differentiated() -> None:
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx, pose_enabled=True)
        offered = record_samples(node)
        pub = rig.node.create_publisher(PoseStamped, "rod_tip/pose", 100)
        try:
            assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 10.0)
            for k in range(6):
                t = T0 + 0.004 * k
                msg = PoseStamped()
                msg.header.stamp = stamp(t)
                msg.header.frame_id = "world"
                msg.pose.position.x = 0.3 + 2.5 * (t - T0)
                msg.pose.position.z = 1.8 - 0.5 * (t - T0)
                msg.pose.orientation.w = 1.0
                pub.publish(msg)
            assert spin_until(ex, lambda: node.live.buffer.counters.accepted == 5, 5.0)
            t_mid = np.array([o[0] for o in offered])
            np.testing.assert_allclose(t_mid, T0 + 0.002 + 0.004 * np.arange(5), atol=1e-6)
            np.testing.assert_allclose([o[1] for o in offered], 2.5, atol=1e-5)
            np.testing.assert_allclose([o[2] for o in offered], -0.5, atol=1e-5)
        finally:
            cleanup(node, rig, ex)


def test_solver_failure_resets_line_reports_error_publishes_only_finite() -> None:
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx)
        try:
            stream(ex, rig, T0, T0 + 0.1, lambda t: (1.0, 0.0))
            assert spin_until(ex, lambda: node.live.sim.time > 0.05, 5.0)
            real_step = node.live.sim.step
            calls = {"n": 0}

            def failing_step(rod_tip, t_max=None):
                calls["n"] += 1
                if calls["n"] == 1:
                    calls["newest"] = node.live.buffer.newest_stamp
                    raise SolverFailure("injected: not converged")
                return real_step(rod_tip, t_max)

            node.live.sim.step = failing_step
            stream(ex, rig, T0 + 0.105, T0 + 0.3, lambda t: (1.0, 0.0))
            assert spin_until(ex, lambda: node.live.counts["solver_failures"] == 1, 5.0)
            level, msg, values = node.live.simulation_status(0.0)
            assert level == DiagnosticStatus.ERROR and "injected" in msg
            assert values["solver_failures"] == 1
            # the line was laid out again and follows the input from the failure on
            assert node.live.rod_tip.offset == calls["newest"]
            assert spin_until(ex, lambda: node.live.sim.time > 0.05, 5.0)
            for m in rig.states:
                arr = messages.cloud_to_array(m)
                assert all(np.all(np.isfinite(arr[f])) for f in messages.STATE_FIELDS)
        finally:
            cleanup(node, rig, ex)


def test_non_finite_state_is_never_published() -> None:
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx)
        try:
            stream(ex, rig, T0, T0 + 0.05, lambda t: (1.0, 0.0))
            real_snapshot = node.live.sim.snapshot

            injected = []

            def nan_snapshot():
                snap = real_snapshot()
                if not injected:  # once: the line after the reset is finite again
                    injected.append(True)
                    snap.tension[3] = math.nan
                return snap

            node.live.sim.snapshot = nan_snapshot
            n_before = len(rig.states)
            stream(ex, rig, T0 + 0.055, T0 + 0.2, lambda t: (1.0, 0.0))
            assert spin_until(ex, lambda: node.live.counts["solver_failures"] >= 1, 5.0)
            assert spin_until(ex, lambda: len(rig.states) > n_before + 3, 5.0)
            assert injected
            for m in rig.states:
                assert np.all(np.isfinite(messages.cloud_to_array(m)["tension"]))
        finally:
            cleanup(node, rig, ex)


def test_burst_of_1000_messages_node_stays_responsive() -> None:
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx)
        try:
            for k in range(1000):  # 2 s of 500 Hz input, all at once
                rig.twist(T0 + 0.002 * k, 1.0)
            n_states = len(rig.states)
            assert spin_until(ex, lambda: len(rig.states) >= n_states + 10, 5.0)
            assert spin_until(ex, lambda: node.live.counts["received"] >= 900, 10.0)
            assert node.live.buffer.counters.dropped == 0
            # overload policy: the simulation is within max_lag (plus a step) of the input
            assert spin_until(
                ex,
                lambda: (
                    node.live.buffer.newest_stamp - (node.live.sim.time + node.live.rod_tip.offset)
                    <= node.settings.max_lag + 0.01
                ),
                5.0,
            )
        finally:
            cleanup(node, rig, ex)


def test_unreadable_scenario_file_refused_at_run_time(tmp_path) -> None:
    bad = tmp_path / "broken.yaml"
    bad.write_text("line: [unclosed\n")
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx)
        try:
            for value in (str(tmp_path / "missing.yaml"), str(bad)):
                (res,) = node.set_parameters([Parameter("scenario_file", value=value)])
                assert not res.successful and "scenario_file" in res.reason
            assert node.settings.scenario_file == ""
        finally:
            cleanup(node, rig, ex)


def test_slow_ticks_still_see_all_input_and_skip() -> None:
    """Ticks longer than the timer period (a slow solver) must not hide input in the queue:
    the node knows the newest stamp within a tick and skips input by its overload policy."""
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx, max_lag=0.1, publish_rate=50.0)
        real_step = node.live.sim.step

        def slow_step(rod_tip, t_max=None):
            time.sleep(0.01)  # 10 ms per 5 ms step: half real time at best
            return real_step(rod_tip, t_max)

        node.live.sim.step = slow_step
        try:
            t_last = stream(ex, rig, T0, T0 + 1.0, lambda t: (1.0, 0.0), rate=500.0)
            ticks = node.live.counts["published"]
            assert spin_until(ex, lambda: node.live.counts["published"] >= ticks + 2, 5.0)
            assert node.live.buffer.newest_stamp == t_last  # nothing left hidden in the queue
            assert node.live.counts["skips"] > 0
            lag = t_last - (node.live.sim.time + node.live.rod_tip.offset)
            assert lag <= 0.1 + 0.1  # max_lag plus about one tick of input
        finally:
            cleanup(node, rig, ex)


FLOOD_PUBLISHER = """
import sys, time
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
rate, seconds, t0 = float(sys.argv[1]), float(sys.argv[2]), 1000.0
rclpy.init()
node = rclpy.create_node("flood")
pub = node.create_publisher(
    TwistStamped, "/rod_tip/twist",
    QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT),
)
deadline = time.monotonic() + 20.0
while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.01)
time.sleep(0.25)
msg = TwistStamped()
msg.header.frame_id = "world"
msg.twist.linear.x = 1.0
wall0, k, n = time.monotonic(), 0, int(rate * seconds)
while k < n:
    due = int((time.monotonic() - wall0) * rate)  # messages due by now: publish them
    while k < min(due, n):
        t = t0 + k / rate
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int(round((t % 1) * 1e9))
        pub.publish(msg)
        k += 1
    time.sleep(0.0005)
print(k, time.monotonic() - wall0, flush=True)
node.destroy_node()
rclpy.shutdown()
"""


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_flood_10khz_memory_bounded_output_rate_kept(tmp_path) -> None:
    """Issue 6's flood, shortened (3 s instead of 10 s): 10 kHz of twists from another
    process. The node stays responsive (ticks and publishes at its rate), its input buffer
    stays within buffer_size and its memory does not grow."""
    seconds, rate = 3.0, 10_000.0
    with ros_context() as (ctx, domain_id):
        node, rig, ex = make(ctx, buffer_size=2000)
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
        flood = subprocess.Popen(
            [sys.executable, "-c", FLOOD_PUBLISHER, str(rate), str(seconds)],
            env=env, stdout=subprocess.PIPE, stderr=(tmp_path / "flood.log").open("w"),
            text=True, start_new_session=True,
        )  # fmt: skip
        try:
            assert spin_until(ex, lambda: node.live.counts["received"] > 0, 30.0)
            spin_until(ex, lambda: False, 0.5)  # flood under way
            rss0, states0, wall0 = _rss_bytes(), len(rig.states), time.monotonic()
            buffered = []
            while flood.poll() is None and time.monotonic() < wall0 + 30.0:
                ex.spin_once(timeout_sec=0.01)
                buffered.append(len(node.live.buffer))
            wall = time.monotonic() - wall0
            states = len(rig.states) - states0
            received = node.live.counts["received"]
            sent = int(flood.communicate(timeout=10)[0].split()[0])
            assert sent == int(rate * seconds)
            # The node takes what it can (some 1-2 kHz here: rclpy spends 0.2-0.5 ms per
            # message, and this process also runs the rig); best effort KEEP_LAST drops the
            # rest, oldest first. It must keep taking input and stay within its buffer.
            assert received > 1000, (received, sent)
            assert max(buffered) <= 2000
            # Output: measured about 35 Hz of the 60 Hz on a 2-core machine with the flood's
            # publisher on the other core; required here: at least half the rate.
            assert states / wall > 0.5 * 60.0, (states, wall)
            assert _rss_bytes() - rss0 < 30e6  # bounded: no growth with the input count
            lag = node.live.buffer.newest_stamp - (node.live.sim.time + node.live.rod_tip.offset)
            assert lag <= node.settings.max_lag + 0.05 or node.live.counts["skips"] == 0
        finally:
            if flood.poll() is None:
                os.killpg(flood.pid, signal.SIGKILL)
                flood.wait()
            cleanup(node, rig, ex)
