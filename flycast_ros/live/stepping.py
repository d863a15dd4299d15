"""Stepping the line after live rod-tip input: pacing, overload and faults (no ROS, no processes).

:class:`LineStepper` owns the simulator and the accepted rod-tip samples. It is told the
samples and the *target*, the input time the line should reach, and steps toward it in
whole steps of the core's schedule. It runs in the node's thread or in a worker process
(:mod:`flycast_ros.live.worker`) alike; the intake of messages and the clock are the
driver's (:mod:`flycast_ros.live.driver`).

Time
----
Simulated time 0 is the first sample after a reset (``rod_tip.offset`` is its input
stamp); a line state is stamped with the input time it belongs to, ``sim.time + offset``.

Stepping
--------
Only whole scheduled steps are taken: a step is taken once the target covers it, so the
line trails the target by less than one step, and the same input gives the same steps.
Past the newest sample (the driver moves the target on with the clock when input is late)
the rod tip is held still: its velocity ramps from the newest sample's to zero over
:data:`HOLD_RAMP` s. When samples come again after the line went past the newest one, the
velocity blends from its held value into the input's over :data:`SKIP_BLEND` s.

Overload policy
---------------
When the line lags the target by more than ``max_lag`` s, input is skipped: the
input-to-simulation offset shifts so that the line continues from its current state with
the newest input (the skipped stretch of rod-tip motion is not simulated), and the rod-tip
velocity blends from its value before the skip into the input's over :data:`SKIP_BLEND` s.
Each skip is counted and the skipped seconds summed; the lag stays bounded by ``max_lag``
plus what one advance can fall behind.

Faults
------
A step the solver cannot do even when retried smaller (SolverFailure), any other error of
the core, or a non-finite state: the line is laid out again at rest at the newest input,
the rod tip's velocity blending from rest into the input's over :data:`SKIP_BLEND` s. No
non-finite state is ever handed on; the failure is counted and logged.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from flycast_ros.core import steps_at_rest
from flycast_ros.core.simulation import LineSnapshot, Simulator
from flycast_ros.live.tip_input import DEFAULT_CAPACITY, RodTipInput

HOLD_RAMP = 0.05
"""s; past the newest sample the rod tip's velocity ramps to zero over this."""

SKIP_BLEND = 0.05
"""s over which the rod-tip velocity blends into the input after a skip, a resume or a reset."""


class Logger(Protocol):
    """A logger: rclpy's node logger, :mod:`logging`'s, or the worker's event queue."""

    def info(self, message: str) -> Any: ...

    def warning(self, message: str) -> Any: ...

    def error(self, message: str) -> Any: ...


def warmed_up(sim: Simulator) -> Simulator:
    """``sim`` after two steps at rest, a snapshot and a reset (:func:`~flycast_ros.core.
    steps_at_rest`), so that lazy imports and first-call costs (numba loading or compiling
    its kernels) do not stall the first real steps or states. Two: the first step from rest
    is backward Euler, the second the scenario's own scheme."""
    steps_at_rest(sim)
    sim.reset()
    return sim


def snapshot_is_finite(snap: LineSnapshot) -> bool:
    """True when every published quantity of ``snap`` is finite (never publish garbage).

    One sum over all of them: a NaN or an infinity makes it non-finite, and so would finite
    values summing past 1e308 (then False, and the line is reset: the safe side); one
    reduction an array rather than four calls, because the worker checks every new state.
    """
    arrays = (snap.s, snap.x, snap.z, snap.tension, snap.shear, snap.curvature, snap.rod_tip_force)
    with np.errstate(invalid="ignore", over="ignore"):  # inf - inf is the answer, not a fault
        return math.isfinite(sum(float(np.add.reduce(a, axis=None)) for a in arrays))


class SimRodTip:
    """The rod tip as the core sees it: velocity at simulation time from the samples.

    ``velocity(t) = buffer.velocity(t + offset)`` up to the newest sample; past it the
    newest velocity ramps to zero over HOLD_RAMP (the rod tip held still); a skip, a
    resume or a start from rest blends from the velocity before it over SKIP_BLEND.
    """

    def __init__(self, buffer: RodTipInput) -> None:
        self.buffer = buffer
        self.offset = 0.0  # input time of simulation time 0, s
        self._ramp_start: float | None = None  # input time the hold's ramp starts; None: newest
        self._blend: tuple[float, np.ndarray] | None = None  # (sim time, velocity) to blend from

    def _input_velocity(self, t: float) -> np.ndarray:
        ti = t + self.offset
        newest = self.buffer.newest_stamp
        if newest is None or ti <= newest:
            return self.buffer.velocity(ti)
        start = newest if self._ramp_start is None else self._ramp_start
        return self.buffer.newest_velocity * max(0.0, 1.0 - (ti - start) / HOLD_RAMP)

    def velocity(self, t: float) -> np.ndarray:
        """[vx, vz] m/s at simulation time ``t``."""
        v = self._input_velocity(t)
        if self._blend is not None:
            t_from, v_from = self._blend
            w = min(max((t - t_from) / SKIP_BLEND, 0.0), 1.0)
            v = (1.0 - w) * v_from + w * v
        return v

    def held(self, t: float) -> bool:
        """Whether simulation time ``t`` lies past the newest sample (the rod tip held)."""
        newest = self.buffer.newest_stamp
        return newest is not None and t + self.offset > newest

    def blend_from(self, t: float) -> None:
        """From simulation time ``t`` the velocity blends from its value there (a blend still
        running included) into the input's over SKIP_BLEND (no jump)."""
        self._blend = (t, self.velocity(t))

    def samples_came(self) -> None:
        """New samples: the hold's ramp, if any, runs from the new newest sample again."""
        self._ramp_start = None

    def skip(self, t: float, seconds: float) -> None:
        """Skip ``seconds`` of input at simulation time ``t``, blending (no jump)."""
        self.blend_from(t)
        self.offset += seconds

    def start_from_rest(self) -> None:
        """The line was laid out again at rest, at simulation time 0, while the input may be
        moving: the velocity blends from rest into the input's over SKIP_BLEND, so a failure
        in mid-cast does not jerk the line from rest to the rod tip's speed in one step (the
        next failure). Past the newest sample the rod tip stays at rest (no replay of the
        hold's ramp) until samples come."""
        self._blend = (0.0, np.zeros(2))
        self._ramp_start = self.offset - HOLD_RAMP

    def expire_blend(self, t: float) -> None:
        """Drop a finished blend once the simulation is past it at time ``t``."""
        if self._blend is not None and t >= self._blend[0] + SKIP_BLEND:
            self._blend = None


@dataclass
class StepperTotals:
    """What a :class:`LineStepper` did since it started (seconds are s)."""

    steps: int = 0
    retries: int = 0
    max_iterations: int = 0  # since the last :meth:`LineStepper.new_window`
    compute: float = 0.0  # wall time spent stepping
    simulated: float = 0.0
    skips: int = 0
    skipped: float = 0.0
    solver_failures: int = 0
    resets: int = 0


@dataclass(frozen=True)
class LineState:
    """A line state to publish: the snapshot, its input stamp (s; NaN for the line laid out
    before any input, which the driver stamps with its clock), the reset generation it
    belongs to and a sequence number that grows with every new state."""

    snapshot: LineSnapshot
    stamp: float
    generation: int
    seq: int


class LineStepper:
    """The simulator driven by rod-tip samples toward a target (see the module docstring).

    ``max_lag`` (s): lag behind the target beyond which input is skipped. ``buffer_size``
    samples are kept at most. ``generation``: the reset generation its first states belong
    to. ``clock`` is ``time.perf_counter`` unless a test or a replay gives another.
    """

    def __init__(
        self,
        sim: Simulator,
        max_lag: float,
        buffer_size: int = DEFAULT_CAPACITY,
        logger: Logger | None = None,
        generation: int = 0,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.sim = sim
        self.max_lag = max_lag
        self.log = logger if logger is not None else logging.getLogger(__name__)
        self.clock = clock
        # samples arrive checked by the intake's rules: none of these bounds drops one
        self.buffer = RodTipInput(buffer_size, max_speed=1e300, jump_back_threshold=1e300)
        self.rod_tip = SimRodTip(self.buffer)
        self.anchored = False  # a first sample has fixed simulation time 0
        self.target: float | None = None  # input time to reach, s
        self.generation = generation
        self.totals = StepperTotals()
        self.last_error = ""
        self.state = LineState(sim.snapshot(), math.nan, generation, 0)

    # ------------------------------------------------------------------ commands
    def add_samples(self, samples: np.ndarray) -> None:
        """Accepted rod-tip samples [n, 3]: input stamp (s), vx, vz (m/s), stamps increasing."""
        if not len(samples):
            return
        if self.anchored and self.rod_tip.held(self.sim.time):
            self.rod_tip.blend_from(self.sim.time)  # input back after the line went past it
        for t, vx, vz in samples:
            self.buffer.add(float(t), float(vx), float(vz))
        if not self.anchored:
            self.anchored = True
            self.rod_tip.offset = float(samples[0, 0])
        self.rod_tip.samples_came()

    def set_target(self, target: float | None) -> None:
        """The input time (s) the line should reach; None before any input."""
        self.target = target

    def reset(self, generation: int, why: str) -> None:
        """Lay the line out at rest; the next sample starts simulation time again. States
        after it carry ``generation``."""
        self.generation = generation
        self.buffer.clear()
        self.anchored = False
        self.target = None
        self.rod_tip = SimRodTip(self.buffer)
        self.rod_tip.start_from_rest()
        self._lay_out()
        self.log.info(f"line reset ({why})")

    def set_max_lag(self, max_lag: float) -> None:
        """A new ``max_lag`` (s), from a parameter change."""
        self.max_lag = max_lag

    def new_window(self) -> None:
        """Start another period of ``totals.max_iterations``."""
        self.totals.max_iterations = 0

    # ------------------------------------------------------------------ stepping
    def advance(self, deadline: float) -> bool:
        """Step toward the target until the clock passes ``deadline``; True when a new state
        is there to publish."""
        if self.target is None or not self.anchored:
            return False
        sim, totals = self.sim, self.totals
        target = self.target - self.rod_tip.offset  # in simulated time
        lag = target - sim.time
        if lag > self.max_lag:  # overload policy: skip input (module docstring)
            self._skip(lag)
            target = sim.time
        t0, wall0 = sim.time, self.clock()
        try:
            while self.clock() < deadline:
                # Only whole steps of the schedule: a step cut short to end exactly on the
                # target costs as much as a full one (and keeps a schedule from growing its
                # step), so the line waits until the target covers the next one; the steps
                # are the schedule's whatever the moments the input came at.
                report = sim.step_within(self.rod_tip, target)
                if report is None:
                    break
                totals.steps += 1
                totals.retries += report.retries
                totals.max_iterations = max(totals.max_iterations, report.iterations)
            if sim.time == t0:
                return False
            snap = sim.snapshot()
            if not snapshot_is_finite(snap):
                raise FloatingPointError("the solver produced a non-finite line state")
        except Exception as exc:  # noqa: BLE001 - any core failure: reset, never crash
            self._solver_failed(exc)
            return True
        finally:
            totals.compute += self.clock() - wall0
        totals.simulated += sim.time - t0
        self.rod_tip.expire_blend(sim.time)
        stamp = sim.time + self.rod_tip.offset
        self.buffer.discard_before(stamp)
        self._new_state(snap, stamp)
        return True

    @property
    def lag(self) -> float:
        """s the line trails the newest sample by (0 before any input, and while the line
        goes on past the newest sample with the clock)."""
        newest = self.buffer.newest_stamp
        if newest is None or not self.anchored:
            return 0.0
        return max(newest - (self.sim.time + self.rod_tip.offset), 0.0)

    def _new_state(self, snap: LineSnapshot, stamp: float) -> None:
        self.state = LineState(snap, stamp, self.generation, self.state.seq + 1)

    def _lay_out(self) -> None:
        self.sim.reset()
        self.totals.resets += 1
        self._new_state(self.sim.snapshot(), self.rod_tip.offset if self.anchored else math.nan)

    def _skip(self, lag: float) -> None:
        self.rod_tip.skip(self.sim.time, lag)
        self.totals.skips += 1
        self.totals.skipped += lag

    def _solver_failed(self, exc: Exception) -> None:
        stamp = self.sim.time + self.rod_tip.offset
        self.totals.solver_failures += 1
        self.last_error = f"{type(exc).__name__}: {exc}"
        self.log.error(f"solver failure at input time {stamp:.3f} s, line reset: {self.last_error}")
        # continue from the newest input with the line laid out again
        newest = self.buffer.newest_stamp
        self.rod_tip.offset = newest if newest is not None else 0.0
        self.rod_tip.start_from_rest()
        self.buffer.discard_before(self.rod_tip.offset)
        self._lay_out()
