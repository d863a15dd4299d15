"""flycast_node under bad input, floods and faults (issue 6), in-process; the input path's
parts (decoding, shedding) directly."""

from __future__ import annotations

import math
import os
import signal
import struct
import subprocess
import sys
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from test_ros_helpers import RosDomain, spin_until
from test_ros_node import T0, make, running, stamp, status, stepper, stream, to_sec

from flycast_ros.core.simulation import SolverFailure
from flycast_ros.live.tip_input import Shedder
from flycast_ros.ros import messages
from flycast_ros.ros.drain import decode_stamped_vector

STEP_FLOOR = 1e-3
"""s; the least a step lasts in the burst test (each step sleeps this long first)."""


def record_samples(node) -> list[tuple[float, float, float]]:
    """Spy on the node's input rules: every (t, vx, vz) offered to them, in order."""
    offered: list[tuple[float, float, float]] = []
    add = node.live.intake.rules.add

    def spy(t: float, vx: float, vz: float):
        offered.append((t, vx, vz))
        return add(t, vx, vz)

    node.live.intake.rules.add = spy
    return offered


def test_wrong_frame_dropped_when_input_frame_is_set() -> None:
    with running(input_frame_id="world") as (node, rig, ex):
        rig.twist(T0, 1.0, frame="map")
        rig.twist(T0 + 0.01, 1.0, frame="world")
        assert spin_until(ex, lambda: node.live.intake.counts["received"] == 2, 5.0)
        assert node.live.intake.counts["wrong_frame"] == 1
        assert node.live.intake.rules.counters.accepted == 1
        assert node.live.intake.rules.newest_stamp == T0 + 0.01


def test_out_of_plane_component_flagged_and_not_simulated() -> None:
    with running() as (node, rig, ex):
        offered = record_samples(node)
        rig.twist(T0, 1.0, vz=0.5, vy=4.0)  # mostly sideways: flagged
        rig.twist(T0 + 0.01, 2.0, vz=0.0, vy=0.1)  # small: not flagged
        assert spin_until(ex, lambda: node.live.intake.counts["received"] == 2, 5.0)
        assert node.live.intake.counts["out_of_plane"] == 1
        assert offered == [(T0, 1.0, 0.5), (T0 + 0.01, 2.0, 0.0)]  # in-plane parts


def test_axis_mapping_parameter() -> None:
    # cast along the frame's -y axis, z up: linear.y = -3 is forward at 3 m/s
    with running(axis_forward="-y", axis_up="+z") as (node, rig, ex):
        offered = record_samples(node)
        rig.twist(T0, 0.0, vz=1.0, vy=-3.0)
        assert spin_until(ex, lambda: node.live.intake.rules.counters.accepted == 1, 5.0)
        assert offered == [(T0, 3.0, 1.0)]
        assert node.live.intake.counts["out_of_plane"] == 0


def test_pose_input_is_differentiated() -> None:
    with running(pose_enabled=True) as (node, rig, ex):
        offered = record_samples(node)
        pub = rig.node.create_publisher(PoseStamped, "rod_tip/pose", 100)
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
        assert spin_until(ex, lambda: node.live.intake.rules.counters.accepted == 5, 5.0)
        t_mid = np.array([o[0] for o in offered])
        np.testing.assert_allclose(t_mid, T0 + 0.002 + 0.004 * np.arange(5), atol=1e-6)
        np.testing.assert_allclose([o[1] for o in offered], 2.5, atol=1e-5)
        np.testing.assert_allclose([o[2] for o in offered], -0.5, atol=1e-5)


def test_solver_failure_resets_line_reports_error_publishes_only_finite() -> None:
    with running() as (node, rig, ex):
        stream(ex, rig, T0, T0 + 0.1, lambda t: (1.0, 0.0))
        assert spin_until(ex, lambda: stepper(node).sim.time > 0.05, 5.0)
        real_step = stepper(node).sim.step_within
        calls = {"n": 0}

        def failing_step(rod_tip, t_end):
            calls["n"] += 1
            if calls["n"] == 1:
                calls["newest"] = node.live.intake.rules.newest_stamp
                raise SolverFailure("injected: not converged")
            return real_step(rod_tip, t_end)

        stepper(node).sim.step_within = failing_step
        stream(ex, rig, T0 + 0.105, T0 + 0.3, lambda t: (1.0, 0.0))
        assert spin_until(ex, lambda: stepper(node).totals.solver_failures == 1, 5.0)
        level, msg, values = status(node)
        assert level == DiagnosticStatus.ERROR and "injected" in msg
        assert values["solver_failures"] == 1
        # the line was laid out again and follows the input from the failure on
        assert stepper(node).rod_tip.offset == calls["newest"]
        assert spin_until(ex, lambda: stepper(node).sim.time > 0.05, 5.0)
        for m in rig.states:
            arr = messages.cloud_to_array(m)
            assert all(np.all(np.isfinite(arr[f])) for f in messages.STATE_FIELDS)


def test_non_finite_state_is_never_published() -> None:
    with running() as (node, rig, ex):
        stream(ex, rig, T0, T0 + 0.05, lambda t: (1.0, 0.0))
        real_snapshot = stepper(node).sim.snapshot

        injected = []

        def nan_snapshot():
            snap = real_snapshot()
            if not injected:  # once: the line after the reset is finite again
                injected.append(True)
                snap.tension[3] = math.nan
            return snap

        stepper(node).sim.snapshot = nan_snapshot
        n_before = len(rig.states)
        stream(ex, rig, T0 + 0.055, T0 + 0.2, lambda t: (1.0, 0.0))
        assert spin_until(ex, lambda: stepper(node).totals.solver_failures >= 1, 5.0)
        assert spin_until(ex, lambda: len(rig.states) > n_before + 3, 5.0)
        assert injected
        for m in rig.states:
            assert np.all(np.isfinite(messages.cloud_to_array(m)["tension"]))


def test_burst_of_1000_messages_is_stepped_through_and_published_on_the_way() -> None:
    """2 s of 500 Hz input arriving at once: the node takes it (none dropped by its rules,
    none shed), steps through all of it (max_lag, 30 s, is above the burst's 2 s: nothing
    skipped) and publishes the line on the way, not once at the end: each tick steps until
    its deadline (step_budget of its period), then publishes. A step is made to last at least
    STEP_FLOOR, so that how far a tick gets is bounded whatever the machine's speed. How fast
    the node catches up, and its output rate meanwhile, are benchmarks/flood.py's."""
    with running() as (node, rig, ex):
        line, dt = stepper(node), node.scenario.get("schedule.dt")
        real_step = line.sim.step_within

        def slow_step(rod_tip, t_end):
            report = real_step(rod_tip, t_end)
            if report is not None:  # a step was taken
                time.sleep(STEP_FLOOR)
            return report

        line.sim.step_within = slow_step
        for k in range(1000):  # 2 s of 500 Hz input, all at once
            rig.twist(T0 + 0.002 * k, 1.0)
        # taken, and the line caught up: it trails the newest input by less than a step
        assert spin_until(
            ex,
            lambda: (
                node.live.intake.counts["received"] >= 900
                and line.buffer.newest_stamp == node.live.intake.rules.newest_stamp
                and line.lag < dt
            ),
            60.0,
        ), (node.live.intake.counts["received"], line.lag)
        assert node.live.intake.rules.counters.dropped == 0
        assert node.input_counts["undecodable"] == 0 and node.shedders["twist"].shed == 0
        assert line.totals.skips == 0 and line.buffer.newest_stamp >= T0 + 1.8
        # a tick's budget holds at most budget / STEP_FLOOR + 1 steps: the line's stamps
        # cross the middle 1.8 s of the burst in strides of at most that many steps
        caught_up = line.buffer.newest_stamp - dt
        assert spin_until(ex, lambda: to_sec(rig.states[-1].header.stamp) >= caught_up, 5.0)
        budget = node.settings.step_budget / node.settings.publish_rate  # s
        stride = (int(budget / STEP_FLOOR) + 1) * dt  # s of input
        stamps = {to_sec(m.header.stamp) for m in rig.states}
        partway = [t for t in stamps if T0 + 0.1 < t < T0 + 1.9]
        assert len(partway) >= math.ceil(1.8 / stride) - 1, sorted(partway)


def test_unreadable_scenario_file_refused_at_run_time(tmp_path) -> None:
    bad = tmp_path / "broken.yaml"
    bad.write_text("line: [unclosed\n")
    with running() as (node, rig, ex):
        for value in (str(tmp_path / "missing.yaml"), str(bad)):
            (res,) = node.set_parameters([Parameter("scenario_file", value=value)])
            assert not res.successful and "scenario_file" in res.reason
        assert node.settings.scenario_file == ""


def test_slow_ticks_still_see_all_input_and_skip() -> None:
    """Ticks longer than the timer period (a slow solver) must not hide input in the queue:
    the node knows the newest stamp within a tick and skips input by its overload policy."""
    with running(max_lag=0.1, publish_rate=50.0) as (node, rig, ex):
        real_step = stepper(node).sim.step_within

        def slow_step(rod_tip, t_end):
            report = real_step(rod_tip, t_end)
            if report is not None:  # 10 ms per 5 ms step: half real time at best
                time.sleep(0.01)
            return report

        stepper(node).sim.step_within = slow_step
        t_last = stream(ex, rig, T0, T0 + 1.0, lambda t: (1.0, 0.0), rate=500.0)
        ticks = node.live.telemetry.counts["published"]
        assert spin_until(ex, lambda: node.live.telemetry.counts["published"] >= ticks + 2, 5.0)
        assert node.live.intake.rules.newest_stamp == t_last  # nothing left hidden in the queue
        assert stepper(node).totals.skips > 0
        # between ticks the line trails its newest sample by at most max_lag (a tick
        # that finds it further behind skips the difference)
        assert stepper(node).lag <= 0.1 + 1e-9


def test_input_is_taken_by_the_tick_not_the_executor() -> None:
    """The executor never runs the input subscriptions (each message would cost it ~0.25 ms);
    the tick takes them, all queued messages at once."""
    with running() as (node, rig, ex):
        node.tick_timer.cancel()
        # a witness of the rig's own, run by the executor: when it has the five, the
        # executor has spun at least five times with the node's input subscriptions ready
        # (in-process, a message reaches every reader of the participant in the publish call)
        seen: list[TwistStamped] = []
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        rig.node.create_subscription(TwistStamped, "rod_tip/twist", seen.append, best_effort)
        assert spin_until(ex, lambda: rig.pub.get_subscription_count() == 2, 10.0)
        for k in range(5):
            rig.twist(T0 + 0.002 * k, 1.0)
        assert spin_until(ex, lambda: len(seen) == 5, 5.0)  # delivered; the node's queued
        assert node.live.intake.counts["received"] == 0
        node._on_tick()
        assert node.live.intake.counts["received"] == 5
        assert node.live.intake.rules.newest_stamp == T0 + 0.008


def test_unstamped_input_is_stamped_at_its_receipt_not_at_the_tick() -> None:
    """Zero stamps are the node clock at the middleware's receipt of the message, not the
    time of the tick that takes it (up to a period, 17 ms, later): 200 Hz unstamped input
    keeps its spacing, none is late."""
    with running() as (node, rig, ex):
        offered = record_samples(node)
        before, after, wall0 = [], [], time.monotonic()
        for k in range(40):  # 0.2 s at 200 Hz, every stamp zero
            before.append(time.time())  # the node clock (ROS time is the system clock)
            rig.twist(0.0, 1.0)
            after.append(time.time())
            while time.monotonic() < wall0 + (k + 1) / 200.0:
                ex.spin_once(timeout_sec=0.001)
        assert spin_until(ex, lambda: len(offered) == 40, 5.0), len(offered)
        assert node.live.intake.counts["zero_stamp"] == 40
        assert node.live.intake.rules.counters.late == 0
        # in-process, the middleware hands a message to the node's reader inside the
        # publish call: its receipt lies between the clock readings around that call (give
        # or take a microsecond, a double's resolution of the epoch time); stamped at the
        # tick that took it, most would be a millisecond or more after the call
        stamps = np.array([t for t, _, _ in offered])
        assert np.all(stamps >= np.array(before) - 1e-6), stamps - before
        assert np.all(stamps <= np.array(after) + 1e-6), stamps - after


def test_undecodable_input_is_counted_and_dropped() -> None:
    with running() as (node, rig, ex):
        rig.pub.publish(b"\x00\x01\x00\x00\xff\xff")  # raw bytes: a truncated TwistStamped
        rig.twist(T0, 1.0)
        assert spin_until(ex, lambda: node.live.intake.counts["received"] == 1, 5.0)
        assert node.input_counts["undecodable"] == 1
        _, _, values = status(node, "input")
        assert values["undecodable"] == 1


def _cdr(encapsulation: bytes, frame: bytes, align: int, order: str) -> bytes:
    """A TwistStamped (stamp 5 s + 7 ns, linear (1.5, -2.5, 3.25)) serialised by hand."""
    body = struct.pack(order + "iII", 5, 7, len(frame) + 1) + frame + b"\0"
    body += b"\0" * (-len(body) % align)
    return encapsulation + body + struct.pack(order + "6d", 1.5, -2.5, 3.25, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("frame", ["", "w", "map", "cast", "world", "base_link", "odom_ü"])
def test_decode_stamped_vector_matches_rclpy(frame: str) -> None:
    """The direct CDR reading gives what rclpy's deserialisation gives, whatever the frame
    id's length (it shifts the vector's 8-byte alignment); PoseStamped reads pose.position."""
    twist = TwistStamped()
    twist.header.stamp, twist.header.frame_id = stamp(T0 + 0.123456789), frame
    twist.twist.linear.x, twist.twist.linear.y, twist.twist.linear.z = 1.5, -2.5, 3.25
    twist.twist.angular.x = 9.0
    got = decode_stamped_vector(serialize_message(twist), TwistStamped, lambda m: m.twist.linear)
    assert got[0] == pytest.approx(T0 + 0.123456789, abs=1e-12)
    assert got[1:] == (frame, (1.5, -2.5, 3.25))
    pose = PoseStamped()
    pose.header = twist.header
    pose.pose.position.x, pose.pose.position.z, pose.pose.orientation.w = 0.3, 1.8, 1.0
    got = decode_stamped_vector(serialize_message(pose), PoseStamped, lambda m: m.pose.position)
    assert got[0] == pytest.approx(T0 + 0.123456789, abs=1e-12)
    assert got[1:] == (frame, (0.3, 0.0, 1.8))


def test_decode_stamped_vector_other_encodings_and_garbage() -> None:
    """Big-endian CDR is read directly; XCDR2 (4-byte alignment) goes through rclpy; what
    neither can read is None. Each hand-made message is checked against rclpy first."""
    linear = lambda m: m.twist.linear  # noqa: E731
    for encapsulation, align, order in ((b"\0\0\0\0", 8, ">"), (b"\0\x07\0\0", 4, "<")):
        raw = _cdr(encapsulation, b"abcd", align, order)  # a 5-byte string: alignments differ
        msg = deserialize_message(raw, TwistStamped)
        assert (msg.header.frame_id, msg.twist.linear.z) == ("abcd", 3.25)
        assert decode_stamped_vector(raw, TwistStamped, linear) == (
            5 + 7e-9, "abcd", (1.5, -2.5, 3.25)
        )  # fmt: skip
    raw = serialize_message(TwistStamped())
    for garbage in (b"", raw[:20], raw[:4] + b"\xff" * 12):
        assert decode_stamped_vector(garbage, TwistStamped, linear) is None


def test_shedder_keeps_one_sample_per_spacing() -> None:
    shed = Shedder(0.25e-3)
    flood = T0 + 1e-4 * np.arange(30)  # 10 kHz: every third sample is kept
    assert [shed.keep(t) for t in flood] == [k % 3 == 0 for k in range(30)]
    assert shed.shed == 20
    # zero stamps, out-of-order and jumping-back stamps always reach the input rules
    assert shed.keep(0.0) and shed.keep(0.0)
    assert shed.keep(flood[-1] - 0.01) and shed.keep(T0 - 5.0) and not shed.keep(T0 - 4.9999)
    slow = Shedder(0.25e-3)  # 500 Hz and 2 kHz with jitter: nothing shed
    assert all(slow.keep(T0 + 0.002 * k) for k in range(50))
    assert all(slow.keep(T0 + 1.0 + 0.0005 * k + 0.0002 * (k % 2)) for k in range(50))
    assert slow.shed == 0


FLOOD_PUBLISHER = """
import struct, sys, time
import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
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
msg = TwistStamped()
msg.header.frame_id = "world"
msg.twist.linear.x = 1.0
raw = bytearray(serialize_message(msg))  # published as bytes, the stamp patched in place:
wall0, k, n = time.monotonic(), 0, int(rate * seconds)  # half the CPU of a message
while k < n:
    due = int((time.monotonic() - wall0) * rate)  # messages due by now: publish them
    while k < min(due, n):
        t = t0 + k / rate
        struct.pack_into("<iI", raw, 4, int(t), int(round((t % 1) * 1e9)))
        pub.publish(bytes(raw))
        k += 1
    time.sleep(0.0005)
print(k, time.monotonic() - wall0, flush=True)
node.destroy_node()
rclpy.shutdown()
"""

def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


class ParameterProbe:
    """Asks the node's parameter service every ``period`` s, one request at a time (a slow
    answer delays the next question), and times the answers."""

    def __init__(self, rig_node, period: float = 0.05) -> None:
        self.client = rig_node.create_client(GetParameters, "/flycast_node/get_parameters")
        self.period = period
        self.pending: tuple[float, object] | None = None
        self.next = 0.0  # monotonic s
        self.answers: list[float] = []  # s

    def poll(self) -> None:
        now = time.monotonic()
        if self.pending is None and now >= self.next:
            request = GetParameters.Request(names=["publish_rate"])
            self.pending = (now, self.client.call_async(request))
            self.next = now + self.period
        elif self.pending is not None and self.pending[1].done():
            self.answers.append(now - self.pending[0])
            self.pending = None


def test_flood_10khz_input_taken_services_memory(ros: RosDomain, tmp_path) -> None:
    """Issue 6's flood, shortened (3 s instead of 10 s; the full one and a burst:
    benchmarks/flood.py): 10 kHz of twists from another process. The node takes the input to
    its end (sheds what it does not need, counted and reported), the line trails it by at
    most max_lag, the output goes on and the parameter service answers, the buffer stays
    within buffer_size and the memory does not grow. The output rate and the service's
    answer times, which depend on the machine's load, are measured by benchmarks/flood.py."""
    seconds, rate, max_lag = 3.0, 10_000.0, 0.2
    node, rig, ex = make(ros, buffer_size=2000, max_lag=max_lag)
    probe = ParameterProbe(rig.node)
    assert spin_until(ex, probe.client.service_is_ready, 10.0)
    flood = subprocess.Popen(
        [sys.executable, "-c", FLOOD_PUBLISHER, str(rate), str(seconds)],
        env=ros.env, stdout=subprocess.PIPE, stderr=(tmp_path / "flood.log").open("w"),
        text=True, start_new_session=True,
    )  # fmt: skip
    try:
        # under way: more than one message per 0.25 ms comes, and the node sheds
        assert spin_until(ex, lambda: node.shedders["twist"].shed > 0, 30.0)
        rss0, states0, deadline = _rss_bytes(), len(rig.states), time.monotonic() + 30.0
        buffered, lags, level = [], [], DiagnosticStatus.OK
        while flood.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
            probe.poll()
            buffered.append(len(stepper(node).buffer))
            lags.append(stepper(node).lag)
            if level == DiagnosticStatus.OK:  # one diagnostics window is enough
                level, message, _ = status(node, "input")
        states, answers = len(rig.states) - states0, len(probe.answers)
        sent = int(flood.communicate(timeout=10)[0].split()[0])
        assert sent == int(rate * seconds)
        # output and services went on through the flood; the question asked last is answered
        assert states > 0 and answers > 0, (states, answers)
        assert spin_until(ex, lambda: probe.pending is None or probe.pending[1].done(), 10.0)
        # input: taken nearly all (the executor path took 11-35 %), 2 of 3 shed, to the end
        shed, received = node.shedders["twist"].shed, node.live.intake.counts["received"]
        assert shed + received > 0.5 * sent and shed > received, (shed, received, sent)
        assert node.live.intake.rules.newest_stamp >= T0 + seconds - 0.01
        assert level == DiagnosticStatus.WARN and "input flood" in message
        assert max(buffered) <= 2000
        assert _rss_bytes() - rss0 < 30e6  # bounded: no growth with the input count
        # between ticks the line trails its newest sample by at most max_lag (a tick that
        # finds it further behind skips the difference)
        assert max(lags) <= max_lag + 1e-9
    finally:
        if flood.poll() is None:
            os.killpg(flood.pid, signal.SIGKILL)
            flood.wait()
