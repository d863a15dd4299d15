"""The node's input, stepping, overload and fault rules (flycast_ros.live), without DDS:
samples and clock times are fed to a LiveCast directly."""

from __future__ import annotations

import math
import subprocess
import sys
import time

import numpy as np
import pytest
from test_ros_helpers import coarse_overrides, default_scenario_file

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.loop import loop_state
from flycast_ros.live.cast import ERROR, HOLD_RAMP, OK, SKIP_BLEND, WARN, LiveCast, SimRodTip
from flycast_ros.live.tip_input import RodTipInput
from flycast_ros.ros.params import Settings

T0 = 1000.0  # s, first input stamp
FOREVER = math.inf  # a tick deadline that never cuts the stepping short


class FakeRecorder:
    """Records what LiveCast hands a recorder."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, int | None]] = []
        self.resets: list[str] = []

    def maybe_log_frame(self, frame, step=None) -> bool:
        if self.frames and frame.t == self.frames[-1][0]:
            return False
        self.frames.append((float(frame.t), step))
        return True

    def reset(self, why: str = "line reset") -> None:
        self.resets.append(why)


def make_live(recorder=None, overrides=None, **settings) -> LiveCast:
    scenario = load_scenario(default_scenario_file(), overrides=overrides or coarse_overrides())
    settings.setdefault("max_lag", 30.0)
    return LiveCast(build_simulator(scenario), Settings(**settings), recorder=recorder)


def feed(live: LiveCast, t_from: float, t_to: float, vel, rate: float = 200.0, tick_every=4):
    """Samples stamped t_from..t_to (received at their stamps), a tick every ``tick_every``
    samples; returns the outputs of the ticks."""
    outputs = []
    n = int(round((t_to - t_from) * rate))
    for k in range(n + 1):
        t = t_from + k / rate
        live.offer_twist(t, "world", vel(t - t_from), t)
        if k % tick_every == 0:
            outputs.append(live.tick(t, FOREVER))
    return outputs


def test_warm_up_readies_the_scheme_of_the_scenario() -> None:
    """After warmed_up the kernels of the scenario's own time scheme are compiled (or loaded
    from numba's cache), not only those of the first step from rest (backward Euler), so the
    first real ticks do not stall. Run in a fresh interpreter: here other tests have called
    the kernels already."""
    code = (
        "from flycast_ros.config.scenario import build_simulator, load_scenario\n"
        "from flycast_ros.core import time_scheme\n"
        "from flycast_ros.live.cast import warmed_up\n"
        f"s = load_scenario({str(default_scenario_file())!r}, {{'solver.time_scheme':"
        " 'generalized_alpha', 'line.length': 2.0, 'solver.ds': 0.1, 'schedule.type': 'fixed',"
        " 'schedule.dt': 0.005})\n"
        "before = len(time_scheme._alpha_rates.signatures)\n"
        "sim = warmed_up(build_simulator(s))\n"
        "print(before, len(time_scheme._alpha_rates.signatures), sim.time)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)  # fmt: skip
    before, after, t = out.stdout.split()
    assert (int(before), float(t)) == (0, 0.0) and int(after) >= 1


def test_follows_input_in_whole_steps_and_stamps_with_input_time() -> None:
    live = make_live()
    assert live.tick(5.0, FOREVER).stamp == 5.0  # before input: the clock, line at rest
    assert live.sim.time == 0.0
    feed(live, T0, T0 + 0.4, lambda t: (2.0, 0.0, 0.0))
    out = live.tick(T0 + 0.4, FOREVER)
    dt = 0.005  # the coarse scenario's fixed step
    assert 0.4 - dt - 1e-9 <= live.sim.time <= 0.4 + 1e-9
    assert out.stamp == pytest.approx(T0 + live.sim.time)
    assert out.snapshot.x[0] == pytest.approx(2.0 * live.sim.time, abs=0.02)
    assert live.counts["received"] == live.buffer.counters.accepted == 81


def test_peak_rod_tip_force_is_kept_with_its_input_stamp() -> None:
    """The exit summary's peak pull is the largest of the ticks' line states' (the states
    the node publishes) and names the input stamp of that state, so a spike in a long run
    can be found in its input; before any line state it names none."""
    live = make_live()
    assert "input stamp" not in live.summary()
    outs = feed(live, T0, T0 + 0.3, lambda t: (0.0 if t < 0.1 else 3.0, 0.0, 0.0))
    forces = [float(np.hypot(*o.snapshot.rod_tip_force)) for o in outs]
    k = int(np.argmax(forces))
    assert abs(outs[k].stamp - (T0 + 0.1)) <= 0.05  # at the rod tip's jump to 3 m/s
    assert (live.peak_tip_force, live.peak_tip_force_stamp) == (forces[k], outs[k].stamp)
    assert f"(input stamp {outs[k].stamp:.3f} s)" in live.summary()


def test_input_rules_are_counted() -> None:
    live = make_live(input_frame_id="world")
    live.offer_twist(T0, "world", (1.0, 0.0, 0.0), T0)
    live.offer_twist(T0 + 0.01, "map", (1.0, 0.0, 0.0), T0)  # wrong frame
    live.offer_twist(T0 + 0.02, "world", (math.nan, 0.0, 0.0), T0)
    live.offer_twist(T0 + 0.03, "world", (500.0, 0.0, 0.0), T0)  # too fast
    live.offer_twist(T0 - 0.005, "world", (1.0, 0.0, 0.0), T0)  # late
    live.offer_twist(T0 + 0.04, "world", (1.0, 4.0, 0.0), T0)  # out of plane, in-plane kept
    live.offer_twist(0.0, "world", (1.0, 0.0, 0.0), T0 + 0.05)  # unstamped: the clock
    c = live.buffer.counters
    assert (c.accepted, c.non_finite, c.too_fast, c.late) == (3, 1, 1, 1)
    assert live.counts["wrong_frame"] == live.counts["out_of_plane"] == 1
    assert live.counts["zero_stamp"] == 1 and live.buffer.newest_stamp == T0 + 0.05
    level, msg, values = live.input_status(time.monotonic(), T0 + 0.05)
    assert level == WARN and "dropped 4" in msg and values["received"] == 7


def test_gap_holds_rod_tip_and_clock_is_followed() -> None:
    live = make_live(input_timeout=0.1)
    feed(live, T0, T0 + 0.2, lambda t: (2.0, 0.0, 0.0))
    live.tick(T0 + 0.2, FOREVER)
    t_stop = live.sim.time
    for k in range(1, 11):  # 0.5 s of clock without input
        live.tick(T0 + 0.2 + 0.05 * k, FOREVER)
    assert live.rod_tip.holding
    assert live.sim.time > t_stop + 0.3
    np.testing.assert_allclose(live.snapshot.tip_velocity, 0.0, atol=1e-9)
    level, msg, _ = live.simulation_status(time.monotonic())
    assert level == WARN and "held" in msg


def test_resuming_after_a_gap_blends_from_rest() -> None:
    """Input back after a hold: the rod tip leaves rest over SKIP_BLEND instead of jumping to
    the speed the buffer interpolates across the gap (the soak's solver failure)."""
    live = make_live(input_timeout=0.1)
    feed(live, T0, T0 + 0.2, lambda t: (2.0, 0.0, 0.0))
    for k in range(1, 11):  # 0.5 s of clock without input: held, the line keeps moving
        live.tick(T0 + 0.2 + 0.05 * k, FOREVER)
    t_held = live.sim.time
    assert live.rod_tip.holding and live.rod_tip.velocity(t_held)[0] == pytest.approx(0.0)
    live.offer_twist(T0 + 0.75, "world", (2.0, 0.0, 0.0), T0 + 0.75)
    live.tick(T0 + 0.75, time.perf_counter() - 1.0)  # notices the input, takes no step
    assert not live.rod_tip.holding and live.sim.time == t_held
    tip = live.rod_tip
    assert tip.velocity(t_held)[0] == pytest.approx(0.0)  # continuous at the resume
    assert tip.velocity(t_held + SKIP_BLEND / 2)[0] < 2.0  # still blending in
    assert tip.velocity(t_held + SKIP_BLEND)[0] == pytest.approx(2.0)


def test_sim_rod_tip_resume_blends_from_the_held_velocity() -> None:
    buf = RodTipInput()
    for k in range(11):  # 2 m/s on input times 0 .. 0.1 s, then nothing
        buf.add(0.01 * k, 2.0, 0.0)
    tip = SimRodTip(buf)
    tip.holding = True
    assert tip.velocity(0.3)[0] == pytest.approx(0.0)  # held, past the ramp
    buf.add(0.5, 2.0, 0.0)  # input back: the buffer interpolates 2 m/s across the gap
    tip.resume(0.3)
    assert tip.velocity(0.3)[0] == pytest.approx(0.0)
    assert tip.velocity(0.3 + SKIP_BLEND / 2)[0] == pytest.approx(1.0)
    assert tip.velocity(0.3 + SKIP_BLEND)[0] == pytest.approx(2.0)


def test_overload_skips_input_and_lag_stays_bounded() -> None:
    live = make_live(max_lag=0.05)
    for k in range(300):  # 0.6 s at 500 Hz, ticks at 50 Hz with no time to step
        t = T0 + 0.002 * k
        live.offer_twist(t, "world", (1.0, 0.0, 0.0), t)
        if k % 10 == 0:
            live.tick(t, time.perf_counter() - 1.0)  # deadline already past
    assert live.counts["skips"] > 0 and live.skipped_total > 0.0
    assert live.buffer.newest_stamp - (live.sim.time + live.rod_tip.offset) <= 0.05 + 0.6
    level, msg, values = live.simulation_status(time.monotonic())
    assert level == WARN and "keep pace" in msg and values["skipped_input"] > 0.0


def test_short_gap_is_caught_up_not_skipped() -> None:
    """A gap just over input_timeout: the hold's jump (the simulation follows the clock) is
    stepped through, also when input resumes before it is caught up (the soak's skips at
    the end of short gaps); once caught up, a lag between max_lag and max_lag +
    input_timeout skips again."""
    live = make_live(input_timeout=0.1, max_lag=0.05)
    past = time.perf_counter() - 1.0  # a deadline that allows no step
    feed(live, T0, T0 + 0.2, lambda t: (1.0, 0.0, 0.0))
    live.tick(T0 + 0.32, past)  # no input for 0.12 s: held, 0.12 s behind the clock
    assert live.rod_tip.holding
    live.offer_twist(T0 + 0.33, "world", (1.0, 0.0, 0.0), T0 + 0.33)
    live.tick(T0 + 0.33, past)  # input back, still 0.13 s behind: more than max_lag
    assert not live.rod_tip.holding and live.counts["skips"] == 0
    live.tick(T0 + 0.33, FOREVER)  # caught up by stepping
    assert live.counts["skips"] == 0 and live.sim.time + live.rod_tip.offset > T0 + 0.32
    feed(live, T0 + 0.335, T0 + 0.44, lambda t: (1.0, 0.0, 0.0), tick_every=1000)
    live.tick(T0 + 0.44, past)  # 0.105 s behind with input coming: skipped
    assert live.counts["skips"] == 1


@pytest.mark.parametrize("discretisation", ["box", "hermite_simpson"])
def test_diagnostics_count_nodes_and_points(discretisation: str) -> None:
    """``points`` is what line/state carries; ``nodes`` the unknowns' nodes, which with
    Hermite-Simpson are every other point (a midpoint between two nodes)."""
    live = make_live(overrides={**coarse_overrides(), "solver.discretisation": discretisation})
    _, _, values = live.simulation_status(time.monotonic())
    nodes = 21  # coarse_overrides: a 2 m line at ds 0.1 m
    assert values["nodes"] == nodes
    assert values["points"] == live.snapshot.s.size == (nodes if discretisation == "box"
                                                        else 2 * nodes - 1)  # fmt: skip


def test_solver_failure_resets_and_reports_error() -> None:
    recorder = FakeRecorder()
    live = make_live(recorder)
    feed(live, T0, T0 + 0.1, lambda t: (1.0, 0.0, 0.0))

    def failing_step(rod_tip, t_max=None):
        raise FloatingPointError("injected")

    live.sim.step = failing_step
    feed(live, T0 + 0.105, T0 + 0.2, lambda t: (1.0, 0.0, 0.0))
    assert live.counts["solver_failures"] >= 1
    level, msg, _ = live.simulation_status(time.monotonic())
    assert level == ERROR and "injected" in msg
    assert live.sim.time == 0.0 and "solver failure" in recorder.resets


def test_after_a_solver_failure_the_rod_tip_starts_from_rest() -> None:
    """A failure in mid-cast lays the line out at rest; the rod tip then blends from rest to
    the input's 20 m/s over SKIP_BLEND instead of jumping to it in the first step."""
    live = make_live()
    feed(live, T0, T0 + 0.1, lambda t: (20.0, 0.0, 0.0))
    take_step = live.sim.step
    failed = []

    def fail_once(rod_tip, t_max=None):
        if not failed:
            failed.append(True)
            raise FloatingPointError("injected")
        return take_step(rod_tip, t_max)

    live.sim.step = fail_once
    feed(live, T0 + 0.105, T0 + 0.11, lambda t: (20.0, 0.0, 0.0))
    assert live.counts["solver_failures"] == 1
    tip = live.rod_tip
    speeds = [tip.velocity(t)[0] for t in (0.0, 0.5 * SKIP_BLEND, SKIP_BLEND, 2 * SKIP_BLEND)]
    np.testing.assert_allclose(speeds, [0.0, 10.0, 20.0, 20.0], atol=1e-9)


def test_a_rod_tip_held_when_the_line_is_reset_stays_at_rest() -> None:
    """While input is missing the rod tip is held still; a reset then must not replay the
    hold's ramp down from the input's last speed."""
    tip = SimRodTip(RodTipInput())
    for k in range(11):
        tip.buffer.add(T0 + 0.01 * k, 20.0, 0.0)
    tip.offset = T0
    tip.holding = True
    tip.offset = tip.buffer.newest_stamp  # as LiveCast does after a failure
    tip.start_from_rest()
    for t in np.linspace(0.0, 3 * HOLD_RAMP, 13):
        np.testing.assert_allclose(tip.velocity(float(t)), [0.0, 0.0], atol=1e-12)


def test_recorder_gets_frames_per_tick_and_resets() -> None:
    recorder = FakeRecorder()
    live = make_live(recorder)
    feed(live, T0, T0 + 0.3, lambda t: (1.0, 0.0, 0.0), tick_every=8)  # 25 Hz ticks
    n_ticks = 1 + 60 // 8
    steps = live.counts["steps"]
    # one frame per tick that moved the line (and the rest shape), never one per step
    assert len(recorder.frames) <= n_ticks + 1 < steps
    assert recorder.frames[-1][1] == steps
    assert live.counts["frames_recorded"] == len(recorder.frames)
    assert live.totals["recording"] >= 0.0
    live.reset("~/reset service")
    assert recorder.resets == ["~/reset service"]
    live.offer_twist(T0 - 10.0, "world", (1.0, 0.0, 0.0), T0)  # not a jump: the line was reset
    live.offer_twist(T0 - 30.0, "world", (1.0, 0.0, 0.0), T0)  # a jump back: reset
    assert recorder.resets[-1] == "input time jumped back"


def test_loop_metrics_of_the_benchmark_stroke() -> None:
    """The benchmark's rod-tip stroke, fed as samples: a loop forms, moves forward and
    turns over; the metrics are those of core.loop for the line published with them. At
    node.yaml's ds (5 cm): at 10 cm the line is 5.8 m off the converged cast after the stop
    and its loop's speed changes sign from frame to frame (median 2.2 m/s, or -0.7 m/s when
    one step is taken in two halves), against 9-17 m/s here."""
    scenario = load_scenario(
        default_scenario_file(),
        overrides={"solver.ds": 0.05, "schedule.type": "fixed", "schedule.dt": 0.005},
    )
    live = LiveCast(build_simulator(scenario), Settings(max_lag=30.0))
    tip = scenario.rod_tip
    outputs = feed(
        live, T0, T0 + 1.13, lambda t: (tip.velocity(t)[0], 0.0, tip.velocity(t)[1]), 500.0, 8
    )
    looped = [o for o in outputs if o.loop.exists]
    assert looped, "no loop formed"
    for o in looped:
        snap = o.snapshot
        assert o.loop == loop_state(snap.s, snap.x, snap.z, snap.curvature)
    speeds = [o.forward_speed for o in looped if np.isfinite(o.forward_speed)]
    assert speeds and np.median(speeds) > 0.0  # the loop travels forward
    assert all(math.isnan(o.turnover_time) for o in outputs[:5])
    level, _, _ = live.simulation_status(time.monotonic())
    assert level == OK


def test_sim_rod_tip_skip_blends_and_hold_ramps() -> None:
    buf = RodTipInput()
    for k in range(101):  # vx = 10 t on input times 0 .. 1 s
        buf.add(0.01 * k, 10.0 * 0.01 * k, 0.0)
    tip = SimRodTip(buf)
    assert tip.velocity(0.2)[0] == pytest.approx(2.0)
    tip.skip(0.2, 0.5)  # continue at input time 0.7 from simulation time 0.2
    assert tip.velocity(0.2)[0] == pytest.approx(2.0)  # no jump at the skip
    mid = 0.2 + SKIP_BLEND / 2
    assert tip.velocity(mid)[0] == pytest.approx(0.5 * 2.0 + 0.5 * 10.0 * (mid + 0.5))
    assert tip.velocity(0.2 + SKIP_BLEND)[0] == pytest.approx(10.0 * (0.7 + SKIP_BLEND))
    tip.expire_blend(0.2 + SKIP_BLEND)
    assert tip._blend is None
    # held still past the newest input (input time 1.0 = simulation time 0.5)
    assert tip.velocity(0.6)[0] == pytest.approx(10.0)  # not holding: last value
    tip.holding = True
    assert tip.velocity(0.5 + HOLD_RAMP / 2)[0] == pytest.approx(5.0)
    assert tip.velocity(0.5 + HOLD_RAMP)[0] == pytest.approx(0.0)
