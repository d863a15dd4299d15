"""Rod-tip input buffer, pose differentiation and axis mapping (pure Python, no DDS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flycast_ros.live.tip_input import (
    AddResult,
    AxisMap,
    PoseDifferentiator,
    RodTipInput,
    finite_difference_velocity,
)


def test_empty_buffer_is_at_rest() -> None:
    buf = RodTipInput()
    assert buf.newest_stamp is None
    np.testing.assert_array_equal(buf.velocity(3.0), [0.0, 0.0])


def test_linear_interpolation_and_holds() -> None:
    buf = RodTipInput()
    assert buf.add(1.0, 2.0, -1.0) is AddResult.ACCEPTED
    assert buf.add(2.0, 4.0, 3.0) is AddResult.ACCEPTED
    assert buf.add(4.0, 0.0, 3.0) is AddResult.ACCEPTED
    assert buf.newest_stamp == 4.0
    assert buf.oldest_stamp == 1.0
    np.testing.assert_allclose(buf.velocity(1.25), [2.5, 0.0])
    np.testing.assert_allclose(buf.velocity(3.0), [2.0, 3.0])
    np.testing.assert_allclose(buf.velocity(2.0), [4.0, 3.0])
    # before the oldest: the oldest value; after the newest: the newest value
    np.testing.assert_allclose(buf.velocity(0.0), [2.0, -1.0])
    np.testing.assert_allclose(buf.velocity(100.0), [0.0, 3.0])


def test_interpolation_matches_numpy_on_random_samples() -> None:
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(1e-3, 5e-3, 300))
    v = rng.normal(size=(300, 2)) * 5.0
    buf = RodTipInput()
    for ti, (vx, vz) in zip(t, v, strict=True):
        buf.add(float(ti), float(vx), float(vz))
    for tq in rng.uniform(t[0], t[-1], 50):
        expected = [np.interp(tq, t, v[:, 0]), np.interp(tq, t, v[:, 1])]
        np.testing.assert_allclose(buf.velocity(float(tq)), expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("sample", "result", "counter"),
    [
        ((1.0, math.nan, 0.0), AddResult.NON_FINITE, "non_finite"),
        ((1.0, 0.0, math.inf), AddResult.NON_FINITE, "non_finite"),
        ((math.nan, 0.0, 0.0), AddResult.NON_FINITE, "non_finite"),
        ((1.0, 60.0, 60.0), AddResult.TOO_FAST, "too_fast"),
        ((0.5, 1.0, 1.0), AddResult.LATE, "late"),
        ((0.9, 1.0, 1.0), AddResult.LATE, "late"),
        ((-5.0, 1.0, 1.0), AddResult.JUMP_BACK, "jump_back"),
    ],
)
def test_bad_samples_dropped_and_counted(sample, result, counter) -> None:
    buf = RodTipInput(max_speed=80.0, jump_back_threshold=1.0)
    buf.add(0.9, 1.0, 0.0)
    before = buf.velocity(10.0).copy()
    assert buf.add(*sample) is result
    assert getattr(buf.counters, counter) == 1
    assert buf.counters.dropped == 1
    assert buf.counters.accepted == 1
    assert len(buf) == 1
    np.testing.assert_array_equal(buf.velocity(10.0), before)


def test_duplicate_stamp_is_late() -> None:
    buf = RodTipInput()
    buf.add(1.0, 1.0, 0.0)
    assert buf.add(1.0, 9.0, 0.0) is AddResult.LATE
    np.testing.assert_array_equal(buf.velocity(1.0), [1.0, 0.0])


def test_speed_limit_is_configurable() -> None:
    buf = RodTipInput(max_speed=5.0)
    assert buf.add(0.0, 3.0, 4.0) is AddResult.ACCEPTED  # exactly 5 m/s
    assert buf.add(0.1, 3.0, 4.1) is AddResult.TOO_FAST


def test_buffer_is_bounded_and_keeps_newest() -> None:
    cap = 50
    buf = RodTipInput(capacity=cap)
    n = 1037
    for k in range(n):
        buf.add(k * 1e-3, k * 0.01, 0.0)
    assert len(buf) == cap
    assert buf.counters.accepted == n
    assert buf.counters.evicted == n - cap
    assert buf.newest_stamp == pytest.approx((n - 1) * 1e-3)
    assert buf.oldest_stamp == pytest.approx((n - cap) * 1e-3)
    # interpolation still right across the window after many slides
    np.testing.assert_allclose(buf.velocity((n - 10.5) * 1e-3), [(n - 10.5) * 0.01, 0.0])
    assert buf._t.size == 2 * cap  # storage never grows


def test_discard_before_keeps_interpolation_point() -> None:
    buf = RodTipInput(capacity=10)
    for k in range(8):
        buf.add(float(k), float(k), 0.0)
    buf.discard_before(4.5)
    assert buf.oldest_stamp == 4.0
    np.testing.assert_allclose(buf.velocity(4.5), [4.5, 0.0])
    # keep adding past the storage end after a discard: values stay right
    for k in range(8, 40):
        buf.add(float(k), float(k), 0.0)
        buf.discard_before(k - 3.5)
    np.testing.assert_allclose(buf.velocity(38.25), [38.25, 0.0])
    assert len(buf) <= 10


def test_clear_forgets_samples_keeps_counters() -> None:
    buf = RodTipInput()
    buf.add(5.0, 1.0, 0.0)
    buf.add(1.0, 1.0, 0.0)  # jump back
    buf.clear()
    assert len(buf) == 0
    assert buf.counters.jump_back == 1
    assert buf.add(1.0, 1.0, 0.0) is AddResult.ACCEPTED


@pytest.mark.parametrize("kwargs", [{"capacity": 1}, {"max_speed": 0.0}, {"max_speed": math.nan}])
def test_invalid_construction(kwargs) -> None:
    with pytest.raises(ValueError):
        RodTipInput(**kwargs)


def test_pose_differentiator_recovers_velocity() -> None:
    diff = PoseDifferentiator()
    vx, vz = 3.0, -1.5
    out = []
    for k in range(5):
        t = 10.0 + 0.002 * k
        r = diff.add(t, 1.0 + vx * (t - 10.0), 2.0 + vz * (t - 10.0))
        if r is not None:
            out.append(r)
    assert len(out) == 4
    for _t_mid, ux, uz in out:
        assert ux == pytest.approx(vx)
        assert uz == pytest.approx(vz)
    assert out[0][0] == pytest.approx(10.001)


def test_pose_differentiator_quadratic_path_midpoint_exact() -> None:
    # x = t^2: the difference quotient equals the derivative at the midpoint exactly
    diff = PoseDifferentiator()
    diff.add(1.0, 1.0, 0.0)
    t_mid, vx, _ = diff.add(1.1, 1.21, 0.0)
    assert vx == pytest.approx(2.0 * t_mid)


def test_pose_differentiator_rejects_bad_poses() -> None:
    diff = PoseDifferentiator()
    assert diff.add(0.0, 0.0, 0.0) is None
    assert diff.add(0.01, math.nan, 0.0) is None
    assert diff.add(-0.5, 0.0, 0.0) is None
    assert diff.non_finite == 1
    assert diff.late == 1
    r = diff.add(0.02, 0.2, 0.0)
    assert r is not None and r[1] == pytest.approx(10.0)


def test_finite_difference_velocity_arrays() -> None:
    t = np.linspace(0.0, 1.0, 11)
    x, z = 2.0 * t, -(t**2)
    t_mid, vx, vz = finite_difference_velocity(t, x, z)
    np.testing.assert_allclose(t_mid, 0.05 + 0.1 * np.arange(10))
    np.testing.assert_allclose(vx, 2.0)
    np.testing.assert_allclose(vz, -2.0 * t_mid)
    with pytest.raises(ValueError):
        finite_difference_velocity([0.0, 0.0], [0, 1], [0, 1])


def test_axis_map_default_and_custom() -> None:
    ident = AxisMap()
    assert ident.to_plane((1.0, 2.0, 3.0)) == (1.0, 3.0, 2.0)
    np.testing.assert_array_equal(ident.to_frame([1.0], [3.0]), [[1.0, 0.0, 3.0]])
    # cast along -y with z up: forward = -y, out of plane = x
    m = AxisMap(forward="-y", up="+z")
    assert m.to_plane((5.0, 2.0, 3.0)) == (-2.0, 3.0, 5.0)
    np.testing.assert_array_equal(m.to_frame([2.0], [3.0]), [[0.0, -2.0, 3.0]])
    # round trip of a random vector lying in the plane
    v = m.to_frame([1.5], [-0.5])[0]
    f, u, o = m.to_plane(tuple(v))
    assert (f, u, o) == (1.5, -0.5, 0.0)


@pytest.mark.parametrize(("fwd", "up"), [("x", "x"), ("+x", "-x"), ("w", "z"), ("++x", "z")])
def test_axis_map_invalid(fwd, up) -> None:
    with pytest.raises(ValueError):
        AxisMap(forward=fwd, up=up)
