"""The node's input, stepping, overload and fault rules (flycast_ros.live), without DDS:
samples and clock times are fed to a LiveDriver stepping in this thread."""

from __future__ import annotations

import logging
import math
import subprocess
import sys

import numpy as np
import pytest
from test_ros_helpers import coarse_overrides, default_scenario_file

from flycast_ros.config.scenario import build_simulator, load_scenario
from flycast_ros.core.loop import loop_state
from flycast_ros.live.driver import LiveDriver
from flycast_ros.live.stepping import HOLD_RAMP, SKIP_BLEND, LineStepper, SimRodTip
from flycast_ros.live.telemetry import ERROR, OK, WARN
from flycast_ros.live.tip_input import RodTipInput
from flycast_ros.live.worker import InlineStepper
from flycast_ros.ros.params import Settings

T0 = 1000.0  # s, first input stamp
FOREVER = math.inf  # a tick deadline that never cuts the stepping short
NOW = -math.inf  # a tick deadline that allows no step
DT = 0.005  # s, the coarse scenario's fixed step
LOG = logging.getLogger("test_live_driver")


class FakeRecorder:
    """Records what LiveDriver hands a recorder."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, int | None]] = []
        self.resets: list[str] = []

    def maybe_log_frame(self, frame, step=None) -> bool:
        self.frames.append((float(frame.t), step))
        return True

    def reset(self, why: str = "line reset") -> None:
        self.resets.append(why)


def make_live(recorder=None, overrides=None, **settings) -> LiveDriver:
    scenario = load_scenario(default_scenario_file(), overrides=overrides or coarse_overrides())
    settings.setdefault("max_lag", 30.0)
    s = Settings(**settings)
    sim = build_simulator(scenario)
    stepper = InlineStepper(LineStepper(sim, s.max_lag, s.buffer_size, LOG))
    return LiveDriver(stepper, s, sim.solver.discretisation.n_nodes(sim.model.grid.s.size),
                      LOG, recorder)  # fmt: skip


def core(live: LiveDriver) -> LineStepper:
    return live.stepper.stepper


def feed(live: LiveDriver, t_from: float, t_to: float, vel, rate: float = 200.0, tick_every=4):
    """Samples stamped t_from..t_to (received at their stamps), a tick every ``tick_every``
    samples, each output published as the node does; returns the outputs."""
    outputs = []
    n = int(round((t_to - t_from) * rate))
    for k in range(n + 1):
        t = t_from + k / rate
        live.offer_twist(t, "world", vel(t - t_from), t)
        if k % tick_every == 0:
            out = live.tick(t, FOREVER)
            if out is not None:
                live.published(out)
                outputs.append(out)
    return outputs


def status(live: LiveDriver, now: float, which: str = "simulation"):
    return dict(live.statuses(now))[which]


def test_warm_up_readies_the_scheme_of_the_scenario() -> None:
    """After warmed_up the kernels of the scenario's own time scheme are compiled (or loaded
    from numba's cache), not only those of the first step from rest (backward Euler), and so
    is the positions' kernel of a state, so the first real steps and states do not stall.
    Run in a fresh interpreter: here other tests have called the kernels already."""
    code = (
        "from flycast_ros.config.scenario import build_simulator, load_scenario\n"
        "from flycast_ros.core import time_scheme\n"
        "from flycast_ros.live.stepping import warmed_up\n"
        f"s = load_scenario({str(default_scenario_file())!r}, {{'solver.time_scheme':"
        " 'generalized_alpha', 'line.length': 2.0, 'solver.ds': 0.1, 'schedule.type': 'fixed',"
        " 'schedule.dt': 0.005})\n"
        "from flycast_ros.core.solvers import collocation\n"
        "kernels = (time_scheme._alpha_rates, collocation.box_positions)\n"
        "before = [len(k.signatures) for k in kernels]\n"
        "sim = warmed_up(build_simulator(s))\n"
        "print(*before, *(len(k.signatures) for k in kernels), sim.time)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)  # fmt: skip
    rates0, positions0, rates, positions, t = out.stdout.split()
    assert (int(rates0), int(positions0), float(t)) == (0, 0, 0.0)
    assert int(rates) >= 1 and int(positions) >= 1  # the states' positions ready too


def test_follows_input_in_whole_steps_and_stamps_with_input_time() -> None:
    live = make_live()
    first = live.tick(5.0, FOREVER)
    assert first is not None and first.stamp == 5.0  # before input: the clock, at rest
    assert live.tick(5.1, FOREVER) is None  # the same state is not published again
    out = feed(live, T0, T0 + 0.4, lambda t: (2.0, 0.0, 0.0))[-1]  # the tick at T0 + 0.4
    sim = core(live).sim
    assert 0.4 - DT - 1e-9 <= sim.time <= 0.4 + 1e-9
    assert out is not None and out.stamp == pytest.approx(T0 + sim.time)
    assert out.snapshot.x[0] == pytest.approx(2.0 * sim.time, abs=0.02)
    assert live.intake.counts["received"] == live.intake.rules.counters.accepted == 81


def test_peak_rod_tip_force_is_kept_with_its_input_stamp() -> None:
    """The exit summary's peak pull is the largest of the published line states' and names
    the input stamp of that state, so a spike in a long run can be found in its input;
    before any line state it names none."""
    live = make_live()
    assert "input stamp" not in live.summary()
    outs = feed(live, T0, T0 + 0.3, lambda t: (0.0 if t < 0.1 else 3.0, 0.0, 0.0))
    forces = [float(np.hypot(*o.snapshot.rod_tip_force)) for o in outs]
    k = int(np.argmax(forces))
    assert abs(outs[k].stamp - (T0 + 0.1)) <= 0.05  # at the rod tip's jump to 3 m/s
    t = live.telemetry
    assert (t.peak_tip_force, t.peak_tip_force_stamp) == (forces[k], outs[k].stamp)
    assert f"(input stamp {outs[k].stamp:.3f} s)" in live.summary()


def test_input_rules_are_counted() -> None:
    live = make_live(input_frame_id="world")
    live.offer_twist(T0, "world", (0.1, 0.0, 0.0), T0)
    live.offer_twist(T0 + 0.01, "map", (1.0, 0.0, 0.0), T0)  # wrong frame
    live.offer_twist(T0 + 0.02, "world", (math.nan, 0.0, 0.0), T0)
    live.offer_twist(T0 + 0.03, "world", (500.0, 0.0, 0.0), T0)  # too fast
    live.offer_twist(T0 - 0.005, "world", (1.0, 0.0, 0.0), T0)  # late
    live.offer_twist(T0 + 0.04, "world", (1.0, 4.0, 0.0), T0)  # out of plane, in-plane kept
    live.offer_twist(0.0, "world", (1.0, 0.0, 0.0), T0 + 0.05)  # unstamped: the clock
    c = live.intake.rules.counters
    assert (c.accepted, c.non_finite, c.too_fast, c.late) == (3, 1, 1, 1)
    counts = live.intake.counts
    assert counts["wrong_frame"] == counts["out_of_plane"] == 1 and counts["started_moving"] == 0
    assert counts["zero_stamp"] == 1 and live.intake.rules.newest_stamp == T0 + 0.05
    level, msg, values = status(live, T0 + 0.05, "input")
    assert level == WARN and "dropped 4" in msg and values["received"] == 7
    level, msg, _ = status(live, T0 + 0.06, "input")  # the next period: nothing dropped
    assert (level, msg) == (OK, "receiving")


def test_input_that_starts_mid_motion_is_reported() -> None:
    """A first sample far from rest (the stroke before it missing): WARN for that period."""
    live = make_live()
    feed(live, T0, T0 + 0.05, lambda t: (12.0, 0.0, 0.0))
    level, msg, values = status(live, T0 + 0.05, "input")
    assert level == WARN and "started mid-motion" in msg and "12.0 m/s" in msg
    assert values["started_moving"] == 1
    assert status(live, T0 + 0.06, "input")[0] == OK


def test_input_stop_keeps_the_line_moving_smoothly_with_the_clock() -> None:
    """When input stops, the line waits for it input_timeout, then goes on at the clock's
    pace: the published stamps advance at every tick by a tick period (within a step of the
    line), no freeze until a long time-out and no catch-up in jumps after it."""
    timeout = 0.03
    live = make_live(input_timeout=timeout)
    last = feed(live, T0, T0 + 0.2, lambda t: (2.0, 0.0, 0.0))[-1].stamp
    tick = 1.0 / 60.0
    clock = T0 + 0.2 + tick * np.arange(1, 61)  # one second of ticks at 60 Hz without input
    outs = [(now, live.tick(now, FOREVER)) for now in clock]
    waited = [now for now, out in outs if out is None]
    # it waits until the clock covers the time-out and one whole step after it
    assert waited == [now for now in clock if now - (T0 + 0.2) < timeout + DT]
    stamps = np.array([last] + [out.stamp for _, out in outs if out is not None])
    assert np.all(np.diff(stamps) <= tick + DT + 1e-9)
    assert stamps[-1] == pytest.approx(clock[-1] - timeout, abs=DT + 1e-9)
    np.testing.assert_allclose(live.snapshot.tip_velocity, 0.0, atol=1e-9)  # held still
    level, msg, _ = status(live, clock[-1])
    assert level == OK and "held still" in msg
    level, msg, _ = status(live, clock[-1], "input")
    assert level == WARN and "stopped mid-motion" in msg  # at 2 m/s when it stopped


def test_an_idle_rod_tip_without_input_is_ok() -> None:
    live = make_live(input_timeout=0.03)
    feed(live, T0, T0 + 0.1, lambda t: (0.0, 0.0, 0.0))
    for k in range(1, 30):
        live.tick(T0 + 0.1 + 0.02 * k, FOREVER)
    level, msg, _ = status(live, T0 + 0.7, "input")
    assert level == OK and msg.startswith("idle")


def test_resuming_after_a_gap_blends_from_rest() -> None:
    """Input back after a hold: the rod tip leaves rest over SKIP_BLEND instead of jumping to
    the speed the buffer interpolates across the gap (the soak's solver failure)."""
    live = make_live(input_timeout=0.1)
    feed(live, T0, T0 + 0.2, lambda t: (2.0, 0.0, 0.0))
    for k in range(1, 11):  # 0.5 s of clock without input: held, the line keeps moving
        live.tick(T0 + 0.2 + 0.05 * k, FOREVER)
    stepper = core(live)
    t_held = stepper.sim.time
    assert stepper.rod_tip.held(t_held)
    assert stepper.rod_tip.velocity(t_held)[0] == pytest.approx(0.0)
    live.offer_twist(T0 + 0.75, "world", (2.0, 0.0, 0.0), T0 + 0.75)
    live.tick(T0 + 0.75, NOW)  # hands the sample on, takes no step
    tip = stepper.rod_tip
    assert stepper.sim.time == t_held and not tip.held(t_held)
    assert tip.velocity(t_held)[0] == pytest.approx(0.0)  # continuous at the resume
    assert tip.velocity(t_held + SKIP_BLEND / 2)[0] < 2.0  # still blending in
    assert tip.velocity(t_held + SKIP_BLEND)[0] == pytest.approx(2.0)


def test_sim_rod_tip_holds_past_the_newest_sample_and_blends_back() -> None:
    buf = RodTipInput()
    for k in range(11):  # 2 m/s on input times 0 .. 0.1 s, then nothing
        buf.add(0.01 * k, 2.0, 0.0)
    tip = SimRodTip(buf)
    assert tip.velocity(0.1 + HOLD_RAMP / 2)[0] == pytest.approx(1.0)  # ramping down
    assert tip.velocity(0.3)[0] == pytest.approx(0.0) and tip.held(0.3)  # held, ramp done
    tip.blend_from(0.3)  # input back: the buffer interpolates 2 m/s across the gap
    buf.add(0.5, 2.0, 0.0)
    tip.samples_came()
    assert tip.velocity(0.3)[0] == pytest.approx(0.0)
    assert tip.velocity(0.3 + SKIP_BLEND / 2)[0] == pytest.approx(1.0)
    assert tip.velocity(0.3 + SKIP_BLEND)[0] == pytest.approx(2.0)


def test_overload_skips_input_and_lag_stays_bounded() -> None:
    live = make_live(max_lag=0.05)
    for k in range(300):  # 0.6 s at 500 Hz, ticks at 50 Hz with no time to step
        t = T0 + 0.002 * k
        live.offer_twist(t, "world", (1.0, 0.0, 0.0), t)
        if k % 10 == 0:
            live.tick(t, NOW)
    stepper = core(live)
    assert stepper.totals.skips > 0 and stepper.totals.skipped > 0.0
    # after each tick the line trails its newest sample by at most max_lag (the tick skips
    # the excess); the samples offered since the last tick are not the stepper's yet
    assert stepper.lag <= 0.05 + 1e-9
    level, msg, values = status(live, T0 + 0.6)
    assert level == WARN and "keep pace" in msg and values["skipped_input"] > 0.0


@pytest.mark.parametrize("discretisation", ["box", "hermite_simpson"])
def test_diagnostics_count_nodes_and_points(discretisation: str) -> None:
    """``points`` is what line/state carries; ``nodes`` the unknowns' nodes, which with
    Hermite-Simpson are every other point (a midpoint between two nodes)."""
    live = make_live(overrides={**coarse_overrides(), "solver.discretisation": discretisation})
    _, _, values = status(live, 0.0)
    nodes = 21  # coarse_overrides: a 2 m line at ds 0.1 m
    assert values["nodes"] == nodes
    assert values["points"] == live.snapshot.s.size == (nodes if discretisation == "box"
                                                        else 2 * nodes - 1)  # fmt: skip


def test_solver_failure_resets_and_reports_error() -> None:
    live = make_live()
    feed(live, T0, T0 + 0.1, lambda t: (1.0, 0.0, 0.0))
    stepper = core(live)

    def failing_step(rod_tip, t_end):
        raise FloatingPointError("injected")

    stepper.sim.step_within = failing_step
    outs = feed(live, T0 + 0.105, T0 + 0.2, lambda t: (1.0, 0.0, 0.0))
    assert stepper.totals.solver_failures >= 1
    level, msg, _ = status(live, T0 + 0.2)
    assert level == ERROR and "injected" in msg
    assert stepper.sim.time == 0.0
    assert outs and all(np.all(np.isfinite(o.snapshot.x)) for o in outs)


def test_after_a_solver_failure_the_rod_tip_starts_from_rest() -> None:
    """A failure in mid-cast lays the line out at rest; the rod tip then blends from rest to
    the input's 20 m/s over SKIP_BLEND instead of jumping to it in the first step."""
    live = make_live()
    feed(live, T0, T0 + 0.1, lambda t: (20.0, 0.0, 0.0))
    stepper = core(live)
    take_step = stepper.sim.step_within
    failed = []

    def fail_once(rod_tip, t_end):
        if not failed:
            failed.append(True)
            raise FloatingPointError("injected")
        return take_step(rod_tip, t_end)

    stepper.sim.step_within = fail_once
    feed(live, T0 + 0.105, T0 + 0.105, lambda t: (20.0, 0.0, 0.0))  # a tick: the failure
    assert stepper.totals.solver_failures == 1
    for k in range(1, 21):  # input after it, handed on without a step
        live.offer_twist(T0 + 0.105 + 0.005 * k, "world", (20.0, 0.0, 0.0), T0 + 0.2)
    live.tick(T0 + 0.2, NOW)
    tip = stepper.rod_tip
    speeds = [tip.velocity(t)[0] for t in (0.0, 0.5 * SKIP_BLEND, SKIP_BLEND, 2 * SKIP_BLEND)]
    np.testing.assert_allclose(speeds, [0.0, 10.0, 20.0, 20.0], atol=1e-9)


def test_a_rod_tip_held_when_the_line_is_reset_stays_at_rest() -> None:
    """Past the newest sample the rod tip is held still; a reset then must not replay the
    hold's ramp down from the input's last speed."""
    tip = SimRodTip(RodTipInput())
    for k in range(11):
        tip.buffer.add(T0 + 0.01 * k, 20.0, 0.0)
    tip.offset = tip.buffer.newest_stamp  # as LineStepper does after a failure
    tip.start_from_rest()
    for t in np.linspace(0.0, 3 * HOLD_RAMP, 13):
        np.testing.assert_allclose(tip.velocity(float(t)), [0.0, 0.0], atol=1e-12)


def test_recorder_gets_the_published_states_and_resets() -> None:
    recorder = FakeRecorder()
    live = make_live(recorder)
    outs = feed(live, T0, T0 + 0.3, lambda t: (1.0, 0.0, 0.0), tick_every=8)  # 25 Hz ticks
    steps = core(live).totals.steps
    # one call per published state (the recorder picks its own frames), never one per step
    assert len(recorder.frames) == len(outs) < steps
    assert recorder.frames[-1] == (outs[-1].snapshot.t, steps)
    assert live.telemetry.counts["frames_recorded"] == len(recorder.frames)
    live.reset("~/reset service")
    assert recorder.resets == ["~/reset service"]
    live.offer_twist(T0 - 10.0, "world", (1.0, 0.0, 0.0), T0)  # not a jump: the line was reset
    live.offer_twist(T0 - 30.0, "world", (1.0, 0.0, 0.0), T0)  # a jump back: reset
    assert recorder.resets[-1].startswith("input time jumped back")


def test_no_state_of_a_line_from_before_a_reset_is_published() -> None:
    live = make_live()
    feed(live, T0, T0 + 0.1, lambda t: (1.0, 0.0, 0.0))
    live.offer_twist(T0 + 0.105, "world", (1.0, 0.0, 0.0), T0 + 0.105)
    live.send(T0 + 0.105)
    live.reset("~/reset service")
    out = live.tick(T0 + 0.2, FOREVER)  # only the line laid out again, stamped by the clock
    assert out is not None and out.stamp == T0 + 0.2 and out.snapshot.t == 0.0


def test_loop_metrics_of_the_benchmark_stroke() -> None:
    """The benchmark's rod-tip stroke, fed as samples: a loop forms and moves forward; the
    metrics are those of core.loop for the line published with them."""
    scenario = load_scenario(
        default_scenario_file(),
        overrides={"solver.ds": 0.05, "schedule.type": "fixed", "schedule.dt": 0.005},
    )
    sim = build_simulator(scenario)
    live = LiveDriver(InlineStepper(LineStepper(sim, 30.0)), Settings(max_lag=30.0),
                      sim.model.grid.s.size, LOG)  # fmt: skip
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
    assert status(live, T0 + 1.13)[0] == OK


def test_sim_rod_tip_skip_blends() -> None:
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
