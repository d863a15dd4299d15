"""Live casting: the input, stepping, pacing and fault rules of flycast_node, without ROS.

:class:`LiveCast` is fed rod-tip samples (input stamps and the node clock's time of
receipt) and, once per tick, steps the simulator and says what to publish. It uses only the
core, the rod-tip input buffer (:mod:`flycast_ros.live.tip_input`, numpy only) and, when given
one, a rerun recorder; the ROS node wires it to topics, timers and services, and the rules
below can be tested without DDS.

Time
----
Simulated time 0 is the first accepted input stamp (``rod_tip.offset`` is the input time of
simulated time 0); the stamp of what is published is the input time the line state belongs
to (before any input, and after a reset until new input: the node clock).

Input rules (each counted; WARN in the ``input`` status while it happens)
-------------------------------------------------------------------------
* Non-finite components, or speed above ``max_speed``: dropped.
* Stamp not newer than the newest one (out of order, duplicated): dropped.
* Stamp older than the newest by more than ``jump_back_threshold`` (a bag in a loop, a
  /clock reset): the line is reset (logged) and the input starts over from this sample.
* Stamp exactly zero (an unstamped message): stamped with the node's clock on receipt.
* ``input_frame_id`` non-empty and the message's frame differs: dropped.
* Out-of-plane component (the frame axis normal to the cast plane): not simulated; the
  in-plane part is used. Counted as ``out_of_plane`` when it exceeds ``out_of_plane_ratio``
  times the in-plane speed (and 0.5 m/s).
* Before the first input the line rests laid out (not stepped). When no input arrives for
  ``input_timeout`` s, the rod tip is held still: its velocity ramps from the last value to
  zero over :data:`HOLD_RAMP` s after the newest stamp, and the simulation keeps following
  the clock so the line goes on moving (falls, straightens) until input resumes. When it
  resumes, the velocity blends from the held value to the input's over SKIP_BLEND s.

Stepping (:meth:`LiveCast.tick`)
--------------------------------
Each tick steps the simulator toward the input time of the newest sample (the core's
schedule chooses the steps, the rod-tip velocity is interpolated at solver times) until a
wall-clock deadline (the node gives ``step_budget`` of its tick period). Only whole
scheduled steps are taken: the simulation waits until the input covers the next step, so
it trails the newest input by less than one step.

Overload policy
---------------
When the simulation lags the newest input by more than ``max_lag`` s (while the rod tip is
held for missing input: lags the clock by more than ``max_lag + input_timeout``; the jump
by ``input_timeout`` when the gap is noticed is stepped through, also when input resumes
before it is: after the hold the wider bound shrinks with what is left of the jump, so lag
that builds up anew counts against ``max_lag`` alone), input is skipped: the
input-to-simulation time offset shifts so that the simulation continues from its current
state with the newest input (the skipped stretch of rod-tip motion is not simulated; the
rod-tip velocity blends from its value before the skip into the input's over
:data:`SKIP_BLEND` s, so a skip is not a velocity jump). Each skip is counted, the skipped
seconds are summed, and the ``simulation`` status is WARN ("cannot keep pace") while it
happens; the lag therefore stays bounded by ``max_lag`` plus one tick rather than growing.

Faults
------
A step the solver cannot do even when retried smaller (SolverFailure), any other error of
the core, or a non-finite state: the line is reset (laid out again at rest at the newest
input time, the rod tip's velocity blending from rest to the input's over :data:`SKIP_BLEND`
s), nothing non-finite is published, the event is logged and the ``simulation`` status is
ERROR for :data:`ERROR_HOLD` s.

Recording
---------
A recorder (:class:`flycast_ros.viz.rerun_log.CastLogger`) gets the line after each tick
through ``maybe_log_frame`` (at its own rate, never every solver step) and ``reset`` when the
line is laid out again; the wall time it takes is measured (``recording_load``).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from flycast_ros.core.loop import LoopState, LoopTracker
from flycast_ros.core.rod_tip import HeldStill
from flycast_ros.core.simulation import LineSnapshot, Simulator, SolverFailure
from flycast_ros.live.tip_input import AddResult, AxisMap, PoseDifferentiator, RodTipInput

HOLD_RAMP = 0.05
"""s; after the newest input, while input is missing, the rod-tip velocity ramps to zero."""

SKIP_BLEND = 0.05
"""s over which the rod-tip velocity blends into the input after a skip (overload policy)."""

ERROR_HOLD = 5.0
"""s of wall time the simulation status stays ERROR after a solver failure."""

SKIP_WARNING_PERIOD = 1.0
"""s of wall time between two "cannot keep pace" log lines."""

OK, WARN, ERROR = b"\x00", b"\x01", b"\x02"
"""Status levels, the bytes of diagnostic_msgs/DiagnosticStatus's OK, WARN and ERROR."""


class LiveSettings(Protocol):
    """The settings :class:`LiveCast` reads (:class:`flycast_ros.ros.params.Settings`)."""

    input_frame_id: str
    axis_forward: str
    axis_up: str
    max_speed: float
    jump_back_threshold: float
    out_of_plane_ratio: float
    buffer_size: int
    input_timeout: float
    max_lag: float


class Recorder(Protocol):
    """What :class:`LiveCast` calls on a recorder (CastLogger has it)."""

    def maybe_log_frame(self, frame: LineSnapshot, step: int | None = None) -> bool: ...

    def reset(self, why: str = "line reset") -> None: ...


class Logger(Protocol):
    """A logger: rclpy's node logger or :mod:`logging`'s."""

    def info(self, message: str) -> Any: ...

    def warning(self, message: str) -> Any: ...

    def error(self, message: str) -> Any: ...


def warmed_up(sim: Simulator) -> Simulator:
    """``sim`` after two steps at rest and a reset, so that lazy imports and first-call costs
    (numba compiling on a cold cache: seconds) do not stall the first real ticks. Two: the
    first step from rest is backward Euler, the second the scenario's own scheme."""
    try:
        for _ in range(2):
            sim.step(HeldStill(), None)
    except SolverFailure:
        pass
    sim.reset()
    return sim


class SimRodTip:
    """The rod tip as the core sees it: velocity at simulation time from the input buffer.

    ``velocity(t) = buffer.velocity(t + offset)``, except past the newest stamp while input
    is missing, where it ramps to zero over HOLD_RAMP (the rod tip held still).
    """

    def __init__(self, buffer: RodTipInput) -> None:
        self.buffer = buffer
        self.offset = 0.0  # input time of simulation time 0, s
        self._hold_stamp: float | None = None  # newest input stamp when the hold began
        self._blend: tuple[float, np.ndarray] | None = None  # (sim time, velocity) of a skip

    @property
    def holding(self) -> bool:
        """Input is missing: the rod tip is held still after the newest stamp."""
        return self._hold_stamp is not None

    @holding.setter
    def holding(self, value: bool) -> None:
        if not value:
            self._hold_stamp = None
        elif self._hold_stamp is None:
            newest = self.buffer.newest_stamp
            self._hold_stamp = newest if newest is not None else -math.inf

    def _input_velocity(self, t: float) -> np.ndarray:
        ti = t + self.offset
        v = self.buffer.velocity(ti)
        # the ramp runs from the stamp the hold began at, so a sample arriving before the
        # resume (see resume) does not change the held velocity
        if self._hold_stamp is not None and ti > self._hold_stamp:
            v = self.buffer.velocity(self._hold_stamp)
            v = v * max(0.0, 1.0 - (ti - self._hold_stamp) / HOLD_RAMP)
        return v

    def skip(self, t: float, seconds: float) -> None:
        """Skip ``seconds`` of input at simulation time ``t``; the velocity blends linearly
        from its value before the skip to the input's over SKIP_BLEND s (no jump)."""
        self._blend = (t, self.velocity(t))  # includes a blend still running
        self.offset += seconds

    def resume(self, t: float) -> None:
        """Input is back after a hold, at simulation time ``t``: the velocity blends from the
        held value to the input's over SKIP_BLEND s. Without it the buffer's interpolation
        across the gap would jump the rod tip from rest to speed within one step (seen as
        a solver failure in the soak, benchmarks/results/soak.md)."""
        self._blend = (t, self.velocity(t))  # still holding: the held velocity
        self.holding = False

    def start_from_rest(self) -> None:
        """The line was laid out again at rest, at simulation time 0, while the input may be
        moving: the velocity blends from rest to the input's over SKIP_BLEND s. Without it
        a failure in mid-cast jerks the line from rest to the rod tip's speed in one step,
        the next failure (``benchmarks/live_replay.py``: 140 N and a second failure within
        2 ms of a reset at 25 m/s). A hold goes on, its ramp already run out."""
        self._blend = (0.0, np.zeros(2))
        if self._hold_stamp is not None:
            self._hold_stamp = self.offset - HOLD_RAMP

    def velocity(self, t: float) -> np.ndarray:
        """[vx, vz] m/s at simulation time ``t``."""
        v = self._input_velocity(t)
        if self._blend is not None:
            t_skip, v_skip = self._blend
            w = min(max((t - t_skip) / SKIP_BLEND, 0.0), 1.0)
            v = (1.0 - w) * v_skip + w * v
        return v

    def expire_blend(self, t: float) -> None:
        """Drop a finished skip blend once the simulation is past it at time ``t``."""
        if self._blend is not None and t >= self._blend[0] + SKIP_BLEND:
            self._blend = None


@dataclass
class Window:
    """Statistics of one diagnostics period."""

    wall_start: float = field(default_factory=time.monotonic)
    sim_advanced: float = 0.0
    compute: float = 0.0
    recording: float = 0.0
    steps: int = 0
    retries: int = 0
    max_iterations: int = 0
    skips: int = 0
    skipped: float = 0.0
    received: int = 0
    dropped: int = 0
    out_of_plane: int = 0
    published: int = 0


@dataclass(frozen=True)
class Output:
    """What one tick publishes: the line at input time ``stamp`` (s) and its loop metrics
    (``forward_speed`` m/s and ``turnover_time`` s of simulated time, NaN when undefined)."""

    stamp: float
    snapshot: LineSnapshot
    loop: LoopState
    forward_speed: float
    turnover_time: float


class LiveCast:
    """A simulator driven by live rod-tip input, by the rules of the module docstring.

    ``settings``: see :class:`LiveSettings`; ``logger`` gets the resets, skips and faults;
    ``recorder`` (optional) gets the line frames.
    """

    def __init__(
        self,
        sim: Simulator,
        settings: LiveSettings,
        logger: Logger | None = None,
        recorder: Recorder | None = None,
    ) -> None:
        self.sim = sim
        self.log = logger if logger is not None else logging.getLogger(__name__)
        self.recorder = recorder
        self.buffer = RodTipInput(
            settings.buffer_size, settings.max_speed, settings.jump_back_threshold
        )
        self.configure(settings)
        self.rod_tip = SimRodTip(self.buffer)
        self.poses = PoseDifferentiator()
        self.loop = LoopTracker()
        self.anchored = False  # a first sample has fixed simulation time 0
        self.last_receipt: float | None = None  # node-clock time of the last accepted sample
        self.receipt_offset = 0.0  # newest stamp minus its receipt time, s
        self.snapshot = sim.snapshot()
        self.counts = {"received": 0, "wrong_frame": 0, "zero_stamp": 0, "out_of_plane": 0,
                       "resets": 0, "solver_failures": 0, "skips": 0, "published": 0,
                       "steps": 0, "frames_recorded": 0}  # fmt: skip
        self.totals = {"simulated": 0.0, "compute": 0.0, "recording": 0.0}  # s, since start
        self.skipped_total = 0.0
        self.peak_tip_force = 0.0  # N, largest line pull on the rod tip since start-up
        self.peak_tip_force_stamp = math.nan  # input stamp (s) of the line state with that pull
        self.last_error = ""
        self.error_until = 0.0
        self.window = Window()
        self._last_skip_warning = -math.inf
        self._hold_extra = 0.0  # s of lag allowed beyond max_lag: the hold's jump, left to step

    def configure(self, settings: LiveSettings) -> None:
        """Apply (validated) settings; the buffer's size stays what it was at start-up."""
        self.settings = settings
        self.axes = AxisMap(settings.axis_forward, settings.axis_up)
        self.buffer.max_speed = settings.max_speed
        self.buffer.jump_back_threshold = settings.jump_back_threshold

    def replace_simulator(self, sim: Simulator) -> None:
        """Use a new simulator (the scenario changed): the line is laid out again."""
        self.sim = sim
        self.reset("scenario changed")

    # ---------------------------------------------------------------- input
    def _received(self, stamp: float, frame_id: str, now: float) -> float | None:
        """Count a message; its stamp (the clock for a zero stamp), None for a wrong frame."""
        self.counts["received"] += 1
        self.window.received += 1
        want = self.settings.input_frame_id
        if want and frame_id != want:
            self.counts["wrong_frame"] += 1
            self.window.dropped += 1
            return None
        if stamp == 0.0:
            self.counts["zero_stamp"] += 1
            return now
        return stamp

    def offer_twist(
        self, stamp: float, frame_id: str, linear: tuple[float, float, float], now: float
    ) -> None:
        """One rod-tip velocity (m/s, input frame) stamped ``stamp`` (s), received at node-clock
        time ``now`` (s). Cheap: stored, no physics."""
        t = self._received(stamp, frame_id, now)
        if t is None:
            return
        fwd, up, out = self.axes.to_plane(linear)
        if math.isfinite(out) and abs(out) > max(
            0.5, self.settings.out_of_plane_ratio * math.hypot(fwd, up)
        ):
            self.counts["out_of_plane"] += 1
            self.window.out_of_plane += 1
        self._add_sample(t, fwd, up, now)

    def offer_pose(
        self, stamp: float, frame_id: str, position: tuple[float, float, float], now: float
    ) -> None:
        """One rod-tip position (m, input frame), differentiated into a velocity sample."""
        t = self._received(stamp, frame_id, now)
        if t is None:
            return
        fwd, up, _ = self.axes.to_plane(position)
        sample = self.poses.add(t, fwd, up)
        if sample is not None:
            self._add_sample(*sample, now)

    def _add_sample(self, t: float, vx: float, vz: float, now: float) -> None:
        result = self.buffer.add(t, vx, vz)
        if result is AddResult.JUMP_BACK:
            self.log.warning(
                f"input time jumped back by {self.buffer.newest_stamp - t:.3f} s: line reset"
            )
            self.reset("input time jumped back")
            result = self.buffer.add(t, vx, vz)
        if result is not AddResult.ACCEPTED:
            self.window.dropped += 1
            return
        if not self.anchored:
            self.anchored = True
            self.rod_tip.offset = t
        self.last_receipt = now
        self.receipt_offset = t - now

    def reset(self, why: str) -> None:
        """Lay the line out at rest; the next input sample starts simulation time again."""
        self.sim.reset()
        self.buffer.clear()
        self.poses.reset()
        self.anchored = False
        self.rod_tip.holding = False
        self.rod_tip.start_from_rest()
        self._line_laid_out(why)
        self.log.info(f"line reset ({why})")

    def _line_laid_out(self, why: str) -> None:
        self.snapshot = self.sim.snapshot()
        self.counts["resets"] += 1
        self.loop.reset()
        if self.recorder is not None:
            self.recorder.reset(why)

    # ---------------------------------------------------------------- stepping
    def _target_input_time(self, now: float) -> float | None:
        """Input time the simulation should reach now (None before any input)."""
        newest = self.buffer.newest_stamp
        if not self.anchored or newest is None or self.last_receipt is None:
            return None
        if now < self.last_receipt:  # the clock went back (/clock reset)
            self.last_receipt = now
        holding = now - self.last_receipt > self.settings.input_timeout
        if self.rod_tip.holding and not holding:
            self.rod_tip.resume(self.sim.time)
        self.rod_tip.holding = holding
        if holding:
            return max(newest, now + self.receipt_offset)
        return newest

    def tick(self, now: float, deadline: float) -> Output:
        """Step toward the input at node-clock time ``now`` (s) until ``deadline``
        (``time.perf_counter()`` s), record, and return what to publish."""
        target_input = self._target_input_time(now)
        if target_input is not None:
            self._advance(target_input - self.rod_tip.offset, deadline)
        snap = self.snapshot
        if snap.t != self.loop.t:
            self.loop.update(snap.t, snap.s, snap.x, snap.z, snap.curvature)
        if self.recorder is not None:
            wall0 = time.perf_counter()
            if self.recorder.maybe_log_frame(snap, self.counts["steps"]):
                self.counts["frames_recorded"] += 1
            spent = time.perf_counter() - wall0
            self.window.recording += spent
            self.totals["recording"] += spent
        loop = self.loop
        return Output(self.stamp(now), snap, loop.state, loop.forward_speed, loop.turnover_time)

    def _advance(self, target: float, deadline: float) -> None:
        sim, w = self.sim, self.window
        lag = target - sim.time
        # Holding, the target jumps ahead by input_timeout when the gap is noticed: that part
        # is caught up by stepping, not skipped, also after input resumes (a short gap ends
        # before it is caught up). After the hold the allowance only shrinks, with what is
        # left of the jump: lag that builds up anew counts against max_lag alone.
        excess = lag - self.settings.max_lag
        if self.rod_tip.holding:
            self._hold_extra = self.settings.input_timeout
        else:
            self._hold_extra = min(self._hold_extra, max(excess, 0.0))
        if excess > self._hold_extra:  # overload policy: skip input (module docstring)
            self._skip(lag)
            target = sim.time
        t0, wall0 = sim.time, time.perf_counter()
        try:
            while time.perf_counter() < deadline:
                # Only whole steps of the schedule: a step cut short to end exactly on the
                # newest stamp costs as much as a full one (and keeps an adaptive schedule
                # from growing its step), so the simulation waits for input to cover it.
                if sim.time + sim.next_dt(self.rod_tip) > target + 1e-9:
                    break
                report = sim.step(self.rod_tip, target)
                w.steps += 1
                self.counts["steps"] += 1
                w.retries += report.retries
                w.max_iterations = max(w.max_iterations, report.iterations)
            snap = sim.snapshot()
            if not snapshot_is_finite(snap):
                raise FloatingPointError("the solver produced a non-finite line state")
        except Exception as exc:  # noqa: BLE001 - any core failure: reset, never crash
            self._solver_failed(exc)
            return
        finally:
            spent = time.perf_counter() - wall0
            w.compute += spent
            self.totals["compute"] += spent
        w.sim_advanced += sim.time - t0
        self.totals["simulated"] += sim.time - t0
        self.rod_tip.expire_blend(sim.time)
        self.snapshot = snap
        input_time = sim.time + self.rod_tip.offset
        force = float(np.hypot(*snap.rod_tip_force))
        if force > self.peak_tip_force:
            self.peak_tip_force, self.peak_tip_force_stamp = force, input_time
        self.buffer.discard_before(input_time)

    def _skip(self, lag: float) -> None:
        sim, w = self.sim, self.window
        self.rod_tip.skip(sim.time, lag)
        self.counts["skips"] += 1
        self.skipped_total += lag
        w.skips += 1
        w.skipped += lag
        if time.monotonic() - self._last_skip_warning >= SKIP_WARNING_PERIOD:
            self._last_skip_warning = time.monotonic()
            self.log.warning(
                f"cannot keep pace: {lag:.3f} s behind the input at simulated {sim.time:.3f} s, "
                "skipped to the newest input"
            )

    def _solver_failed(self, exc: Exception) -> None:
        input_time = self.sim.time + self.rod_tip.offset
        self.counts["solver_failures"] += 1
        self.last_error = f"{type(exc).__name__}: {exc}"
        self.error_until = time.monotonic() + ERROR_HOLD
        self.log.error(
            f"solver failure at input time {input_time:.3f} s, line reset: {self.last_error}"
        )
        keep = self.buffer.newest_stamp is not None
        self.sim.reset()
        self._line_laid_out("solver failure")
        # continue from the newest input with the line laid out again
        self.rod_tip.offset = self.buffer.newest_stamp if keep else 0.0
        self.rod_tip.start_from_rest()
        self.buffer.discard_before(self.rod_tip.offset)

    # ---------------------------------------------------------------- reporting
    def stamp(self, now: float) -> float:
        """Input time (s) of the current line state; the clock ``now`` before any input."""
        return self.sim.time + self.rod_tip.offset if self.anchored else now

    def published(self) -> None:
        """Count one published line state."""
        self.counts["published"] += 1
        self.window.published += 1

    def simulation_status(self, now_wall: float) -> tuple[bytes, str, dict[str, Any]]:
        """Level, message and values of the ``simulation`` status (``now_wall``: monotonic s)."""
        w = self.window
        wall = max(now_wall - w.wall_start, 1e-9)
        newest = self.buffer.newest_stamp
        input_time = self.sim.time + self.rod_tip.offset
        lag = (newest - input_time) if (self.anchored and newest is not None) else 0.0
        if time.monotonic() < self.error_until:
            level, msg = ERROR, f"solver failure, line reset: {self.last_error}"
        elif w.skips:
            level = WARN
            msg = f"cannot keep pace: skipped {w.skipped:.3f} s of input in {w.skips} jumps"
        elif not self.anchored:
            level, msg = OK, "waiting for rod-tip input; line at rest"
        elif self.rod_tip.holding:
            level, msg = WARN, "no input: rod tip held still"
        else:
            level, msg = OK, "following input"
        snap, totals = self.snapshot, self.totals
        values = {
            "real_time_factor": w.sim_advanced / wall,
            "solver_speed": w.sim_advanced / w.compute if w.compute > 0 else 0.0,
            "compute_load": w.compute / wall,
            "recording_load": w.recording / wall,
            "lag": max(lag, 0.0),
            "sim_time": self.sim.time,
            "input_time": input_time if self.anchored else 0.0,
            "dt": float(snap.dt),
            "iterations": int(snap.iterations),
            "max_iterations": w.max_iterations,
            "steps": w.steps,
            "retries": w.retries,
            "skips": self.counts["skips"],
            "skipped_input": self.skipped_total,
            "solver_failures": self.counts["solver_failures"],
            "resets": self.counts["resets"],
            "published": self.counts["published"],
            "publish_rate": w.published / wall,
            "nodes": int(self.sim.solver.discretisation.n_nodes(snap.s.size)),  # unknowns'
            "points": int(snap.s.size),  # published: with Hermite-Simpson, midpoints too
            "rod_tip_force": float(np.hypot(*snap.rod_tip_force)),
            "peak_rod_tip_force": self.peak_tip_force,
            "simulated_total": totals["simulated"],
            "compute_total": totals["compute"],
            "recording_total": totals["recording"],
            "frames_recorded": self.counts["frames_recorded"],
            "last_error": self.last_error,
        }
        return level, msg, values

    def input_status(self, now_wall: float, now: float) -> tuple[bytes, str, dict[str, Any]]:
        """Level, message and values of the ``input`` status (``now``: node-clock s)."""
        w, c = self.window, self.buffer.counters
        wall = max(now_wall - w.wall_start, 1e-9)
        if w.dropped:
            level, msg = WARN, f"dropped {w.dropped} input samples"
        elif w.out_of_plane:
            level, msg = WARN, f"{w.out_of_plane} samples far out of the cast plane"
        elif self.rod_tip.holding:
            level, msg = WARN, "input timed out"
        elif not self.anchored:
            level, msg = OK, "no input yet"
        else:
            level, msg = OK, "receiving"
        values = {
            "input_rate": w.received / wall,
            "received": self.counts["received"],
            "accepted": c.accepted,
            "non_finite": c.non_finite + self.poses.non_finite,
            "too_fast": c.too_fast,
            "late": c.late + self.poses.late,
            "jump_back": c.jump_back,
            "wrong_frame": self.counts["wrong_frame"],
            "zero_stamp": self.counts["zero_stamp"],
            "out_of_plane": self.counts["out_of_plane"],
            "evicted": c.evicted,
            "buffered": len(self.buffer),
            "last_input_age": (now - self.last_receipt) if self.last_receipt else -1.0,
        }
        return level, msg, values

    def new_window(self, now_wall: float) -> None:
        """Start the next diagnostics period at monotonic time ``now_wall``."""
        self.window = Window(wall_start=now_wall)

    def summary(self) -> str:
        """One line of totals, logged at exit."""
        c, totals = self.buffer.counters, self.totals
        frames = self.counts["frames_recorded"]
        recording = (
            f", recorded {frames} frames ({1e3 * totals['recording'] / frames:.2f} ms each)"
            if frames
            else ""
        )
        peak_at = (f" (input stamp {self.peak_tip_force_stamp:.3f} s)"
                   if math.isfinite(self.peak_tip_force_stamp) else "")  # fmt: skip
        return (
            f"received {self.counts['received']} input messages ({c.accepted} accepted, "
            f"{c.dropped} dropped), published {self.counts['published']} line states, "
            f"simulated {self.sim.time:.3f} s, skipped {self.skipped_total:.3f} s of input, "
            f"peak rod-tip force {self.peak_tip_force:.4g} N{peak_at}, "
            f"{self.counts['solver_failures']} solver failures, {self.counts['resets']} resets"
            f"{recording}"
        )


def snapshot_is_finite(snap: LineSnapshot) -> bool:
    """True when every published quantity of ``snap`` is finite (never publish garbage)."""
    arrays = (snap.s, snap.x, snap.z, snap.tension, snap.shear, snap.curvature, snap.rod_tip_force)
    return all(bool(np.all(np.isfinite(np.asarray(a, dtype=float)))) for a in arrays)
