"""flycast_node under bad input and faults (the cheap part of issue 6), in-process."""

from __future__ import annotations

import math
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
    add = node.buffer.add

    def spy(t: float, vx: float, vz: float):
        offered.append((t, vx, vz))
        return add(t, vx, vz)

    node.buffer.add = spy
    return offered


def test_wrong_frame_dropped_when_input_frame_is_set() -> None:
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx, input_frame_id="world")
        try:
            rig.twist(T0, 1.0, frame="map")
            rig.twist(T0 + 0.01, 1.0, frame="world")
            assert spin_until(ex, lambda: node.counts["received"] == 2, 5.0)
            assert node.counts["wrong_frame"] == 1
            assert node.buffer.counters.accepted == 1
            assert node.buffer.newest_stamp == T0 + 0.01
        finally:
            cleanup(node, rig, ex)


def test_out_of_plane_component_flagged_and_not_simulated() -> None:
    with ros_context() as (ctx, _):
        node, rig, ex = make(ctx)
        offered = record_samples(node)
        try:
            rig.twist(T0, 1.0, vz=0.5, vy=4.0)  # mostly sideways: flagged
            rig.twist(T0 + 0.01, 2.0, vz=0.0, vy=0.1)  # small: not flagged
            assert spin_until(ex, lambda: node.counts["received"] == 2, 5.0)
            assert node.counts["out_of_plane"] == 1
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
            assert spin_until(ex, lambda: node.buffer.counters.accepted == 1, 5.0)
            assert offered == [(T0, 3.0, 1.0)]
            assert node.counts["out_of_plane"] == 0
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
            assert spin_until(ex, lambda: node.buffer.counters.accepted == 5, 5.0)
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
            assert spin_until(ex, lambda: node.sim.time > 0.05, 5.0)
            real_step = node.sim.step
            calls = {"n": 0}

            def failing_step(rod_tip, t_max=None):
                calls["n"] += 1
                if calls["n"] == 1:
                    calls["newest"] = node.buffer.newest_stamp
                    raise SolverFailure("injected: not converged")
                return real_step(rod_tip, t_max)

            node.sim.step = failing_step
            stream(ex, rig, T0 + 0.105, T0 + 0.3, lambda t: (1.0, 0.0))
            assert spin_until(ex, lambda: node.counts["solver_failures"] == 1, 5.0)
            level, msg, values = node.simulation_status(0.0)
            assert level == DiagnosticStatus.ERROR and "injected" in msg
            assert values["solver_failures"] == 1
            # the line was laid out again and follows the input from the failure on
            assert node.rod_tip.offset == calls["newest"]
            assert spin_until(ex, lambda: node.sim.time > 0.05, 5.0)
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
            real_snapshot = node.sim.snapshot

            injected = []

            def nan_snapshot():
                snap = real_snapshot()
                if not injected:  # once: the line after the reset is finite again
                    injected.append(True)
                    snap.tension[3] = math.nan
                return snap

            node.sim.snapshot = nan_snapshot
            n_before = len(rig.states)
            stream(ex, rig, T0 + 0.055, T0 + 0.2, lambda t: (1.0, 0.0))
            assert spin_until(ex, lambda: node.counts["solver_failures"] >= 1, 5.0)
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
            assert spin_until(ex, lambda: node.counts["received"] >= 900, 10.0)
            assert node.buffer.counters.dropped == 0
            # overload policy: the simulation is within max_lag (plus a step) of the input
            assert spin_until(
                ex,
                lambda: (
                    node.buffer.newest_stamp - (node.sim.time + node.rod_tip.offset)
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
        real_step = node.sim.step

        def slow_step(rod_tip, t_max=None):
            time.sleep(0.01)  # 10 ms per 5 ms step: half real time at best
            return real_step(rod_tip, t_max)

        node.sim.step = slow_step
        try:
            t_last = stream(ex, rig, T0, T0 + 1.0, lambda t: (1.0, 0.0), rate=500.0)
            ticks = node.counts["published"]
            assert spin_until(ex, lambda: node.counts["published"] >= ticks + 2, 5.0)
            assert node.buffer.newest_stamp == t_last  # nothing left hidden in the queue
            assert node.counts["skips"] > 0
            lag = t_last - (node.sim.time + node.rod_tip.offset)
            assert lag <= 0.1 + 0.1  # max_lag plus about one tick of input
        finally:
            cleanup(node, rig, ex)
