"""Message builders of flycast_ros.ros.messages (no DDS: messages are only constructed, and
the marker's bytes read back by rmw's deserialiser)."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import PointField
from std_msgs.msg import ColorRGBA, Header
from test_ros_helpers import coarse_overrides, default_scenario_file
from visualization_msgs.msg import Marker

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.simulation import LineSnapshot
from flycast_ros.live.stepping import snapshot_is_finite
from flycast_ros.live.tip_input import AxisMap
from flycast_ros.ros import messages as m
from flycast_ros.viz import colours


def make_snapshot(n: int = 9, seed: int = 3) -> LineSnapshot:
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 2.0, n)
    return LineSnapshot(
        t=0.25,
        s=s,
        x=-s + rng.normal(scale=0.1, size=n),
        z=rng.normal(scale=0.1, size=n),
        tension=rng.uniform(-0.5, 3.0, n),
        shear=rng.normal(size=n),
        curvature=rng.normal(size=n),
        rod_tip_force=np.array([0.7, -0.2]),
        tip_velocity=np.array([1.0, 0.0]),
        fly_velocity=np.array([0.5, -0.1]),
        dt=1e-3,
        iterations=3,
    )


def header() -> Header:
    return Header(stamp=Time(sec=12, nanosec=500), frame_id="cast")


def test_colour_scale_fixed_points() -> None:
    rgb = colours.tension_colours(np.array([-0.1, 0.0, 1.0, 2.0, 5.0]), full_scale=2.0)
    np.testing.assert_allclose(rgb[0], colours.COMPRESSION_RGB)
    np.testing.assert_allclose(rgb[1], [0.0, 1.0, 0.0])
    np.testing.assert_allclose(rgb[2], [1.0, 1.0, 0.0])
    np.testing.assert_allclose(rgb[3], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(rgb[4], [1.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        colours.tension_colours(np.zeros(2), full_scale=0.0)


def marker(*args, **kwargs) -> Marker:
    """:func:`m.line_marker`'s bytes read back as rmw deserialises them."""
    return deserialize_message(m.line_marker(*args, **kwargs), Marker)


def test_marker_layout() -> None:
    snap = make_snapshot()
    msg = marker(snap, header(), width=0.02, full_scale=2.0)
    assert msg.type == Marker.LINE_STRIP and msg.action == Marker.ADD
    assert msg.header.frame_id == "cast" and msg.header.stamp.sec == 12
    assert len(msg.points) == len(msg.colors) == snap.s.size
    assert msg.scale.x == pytest.approx(0.02)
    assert msg.pose.orientation.w == 1.0
    for p, x, z in zip(msg.points, snap.x, snap.z, strict=True):
        assert (p.x, p.y, p.z) == pytest.approx((x, 0.0, z))
    expected = colours.tension_colours(snap.tension, 2.0)
    got = np.array([[c.r, c.g, c.b] for c in msg.colors])
    np.testing.assert_allclose(got, expected, rtol=1e-6)
    assert any(t < 0 for t in snap.tension)  # the colour of compression is exercised


@pytest.mark.parametrize("n", [2, 501])
@pytest.mark.parametrize("frame_id", ["cast", "world_frame"])
def test_marker_bytes_are_rmws(n: int, frame_id: str) -> None:
    """The hand-written serialisation is the message rmw would serialise, field for field
    (padding bytes aside, which rmw leaves unset: equal lengths and an equal message read
    back). The two frame ids put the points' float64 data 4 bytes apart modulo 8, so both
    cases of their alignment padding are exercised."""
    snap = make_snapshot(n=n)
    h = Header(stamp=Time(sec=7, nanosec=123), frame_id=frame_id)
    data = m.line_marker(snap, h, width=0.03, full_scale=2.0, ns="ns", marker_id=4)
    expected = Marker(header=h, ns="ns", id=4, type=Marker.LINE_STRIP, action=Marker.ADD)
    expected.pose.orientation.w = 1.0
    expected.scale.x = 0.03
    expected.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    xz = zip(snap.x, snap.z, strict=True)
    expected.points = [Point(x=float(x), y=0.0, z=float(z)) for x, z in xz]
    rgb = colours.tension_colours(snap.tension, 2.0).astype(np.float32)  # float32 fields
    expected.colors = [ColorRGBA(r=float(r), g=float(g), b=float(b), a=1.0) for r, g, b in rgb]
    rmws = serialize_message(expected)
    assert data[:4] == rmws[:4]  # the encapsulation header
    assert len(data) == len(rmws)
    assert deserialize_message(data, Marker) == expected


def test_state_cloud_round_trip() -> None:
    snap = make_snapshot(n=13)
    msg = m.line_state_cloud(snap, header())
    assert [f.name for f in msg.fields] == list(m.STATE_FIELDS)
    assert all(f.datatype == PointField.FLOAT32 and f.count == 1 for f in msg.fields)
    assert [f.offset for f in msg.fields] == [4 * k for k in range(7)]
    assert msg.point_step == 28 and msg.width == 13 and msg.height == 1
    assert msg.row_step == 28 * 13 and len(msg.data) == 28 * 13
    arr = m.cloud_to_array(msg)
    np.testing.assert_allclose(arr["x"], snap.x, rtol=1e-6)
    np.testing.assert_array_equal(arr["y"], 0.0)
    np.testing.assert_allclose(arr["z"], snap.z, rtol=1e-6, atol=1e-7)
    for name in ("s", "tension", "shear", "curvature"):
        np.testing.assert_allclose(arr[name], getattr(snap, name), rtol=1e-6, atol=1e-7)


def test_axis_map_applies_to_all_outputs() -> None:
    snap = make_snapshot(n=5)
    axes = AxisMap(forward="-y", up="+z")
    cloud = m.cloud_to_array(m.line_state_cloud(snap, header(), axes))
    np.testing.assert_allclose(cloud["y"], -snap.x, rtol=1e-6)
    np.testing.assert_array_equal(cloud["x"], 0.0)
    assert marker(snap, header(), axes).points[2].y == pytest.approx(-snap.x[2])
    w = m.rod_tip_wrench(snap, header(), axes)
    assert (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z) == pytest.approx((0, -0.7, -0.2))


def test_wrench() -> None:
    w = m.rod_tip_wrench(make_snapshot(), header())
    assert w.header.frame_id == "cast"
    assert (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z) == pytest.approx((0.7, 0, -0.2))
    assert (w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("field", ["s", "x", "z", "tension", "shear", "curvature",
                                   "rod_tip_force"])  # fmt: skip
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_snapshot_is_finite_catches_any_published_field(field: str, bad: float) -> None:
    snap = make_snapshot()
    values = getattr(snap, field).copy()
    values[1] = bad
    assert not snapshot_is_finite(replace(snap, **{field: values}))


def test_snapshot_is_finite() -> None:
    snap = make_snapshot()
    assert snapshot_is_finite(snap)
    # infinities of both signs in one array, and in two arrays
    minus = snap.z.copy()
    minus[0] = -math.inf
    both = snap.x.copy()
    both[0], both[1] = math.inf, -math.inf
    with warnings.catch_warnings():  # inf - inf is an answer here, not numpy's warning
        warnings.simplefilter("error")
        assert not snapshot_is_finite(replace(snap, x=both))
    plus = snap.x.copy()
    plus[0] = math.inf
    assert not snapshot_is_finite(replace(snap, x=plus, z=minus))


def test_diagnostics() -> None:
    st = m.diagnostic_status(
        "flycast_node: simulation",
        DiagnosticStatus.WARN,
        "behind input",
        {"real_time_factor": 0.123456789, "iterations": 3, "ok": False},
    )
    arr = m.diagnostics_array(header(), [st])
    assert arr.status[0].level == DiagnosticStatus.WARN
    assert arr.status[0].hardware_id == "flycast_ros"
    kv = {v.key: v.value for v in arr.status[0].values}
    assert kv == {"real_time_factor": "0.123457", "iterations": "3", "ok": "false"}


def test_real_core_snapshot_builds_messages() -> None:
    """With the core's Simulator: a real snapshot goes through every builder."""
    scenario = load_scenario(default_scenario_file(), overrides=coarse_overrides())
    sim = build_simulator(scenario)
    sim.step(scenario.rod_tip, 0.02)
    snap = sim.snapshot()
    assert snapshot_is_finite(snap)
    cloud = m.cloud_to_array(m.line_state_cloud(snap, header()))
    assert cloud.size == snap.s.size
    np.testing.assert_allclose(cloud["tension"], snap.tension, rtol=1e-5, atol=1e-6)
    assert len(marker(snap, header()).points) == snap.s.size
