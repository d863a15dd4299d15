"""flycast_node: live rod-tip twist in, simulated fly line out, in real time.

Wiring only: the physics is :mod:`flycast_ros.core` (built from a scenario by
:mod:`flycast_ros.config.scenario`), the input rules are :mod:`flycast_ros.ros.tip_input`
and the message layouts :mod:`flycast_ros.ros.messages`.

Topics (names are parameters)
-----------------------------
* in  ``rod_tip/twist`` geometry_msgs/TwistStamped, best-effort subscription (matches
  best-effort and reliable publishers), depth ``input_qos_depth``.
* in  ``rod_tip/pose`` geometry_msgs/PoseStamped when ``pose_enabled``: positions
  differentiated to velocities (midpoint first differences).
* out ``line/marker`` visualization_msgs/Marker LINE_STRIP coloured by tension,
  ``line/state`` sensor_msgs/PointCloud2 (x, y, z, s, tension, shear, curvature),
  ``line/rod_tip_force`` geometry_msgs/WrenchStamped, all at ``publish_rate`` with one stamp
  and frame ``frame_id``; ``/diagnostics`` diagnostic_msgs/DiagnosticArray at 1 Hz.
* service ``~/reset`` std_srvs/Trigger: lay the line out again and wait for new input.

Frames and time
---------------
The cast plane is the x-z plane of the input's frame (``axis_forward`` / ``axis_up`` choose
other axes). The published line is in ``frame_id``, whose origin is the rod tip's position
when the input started and whose axes are those of the input frame (a static transform
places it in the world). Time is the input's header stamps: simulated time 0 is the first
accepted stamp and the published stamp is the input time the line state belongs to. With
``use_sim_time`` the node's clock (timers, time-outs, stamps of unstamped input) is /clock.

Input rules (each counted in the ``input`` diagnostics status, WARN while it happens)
------------------------------------------------------------------------------------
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
  zero over ``HOLD_RAMP`` s after the newest stamp, and the simulation keeps following the
  clock so the line goes on moving (falls, straightens) until input resumes.

Stepping and the overload policy
--------------------------------
One timer at ``publish_rate`` does the work: it steps the simulator toward the input time
of the newest sample (the core's time-step schedule chooses the steps, the rod-tip
velocity is interpolated at solver times), for at most ``step_budget`` of the timer period
in wall time, then publishes. Only whole scheduled steps are taken: the simulation waits
until the input covers the next step, so it trails the newest input by less than one step.

Executor: single-threaded. Every callback is short (input callbacks only store a sample;
the tick is bounded by its budget; one solver step is the longest non-interruptible piece),
the simulator is not thread-safe, and under the GIL more threads would not step faster.
Input arriving during a tick waits in the subscription queue (``input_qos_depth``), and
each tick first takes everything queued, so the simulation always knows the newest input
(see ``_drain_inputs``) even when ticks are longer than their period.

When the simulation lags the newest input by more than ``max_lag`` s (while the rod tip is
held for missing input: lags the clock by more than ``max_lag + input_timeout``; the jump
by ``input_timeout`` when the gap is noticed is stepped through), the node skips input:
it shifts the input-to-simulation time offset so that the simulation continues from its
current state with the newest input (the skipped stretch of rod-tip motion is not
simulated; the rod-tip velocity blends from its value before the skip into the input's
over ``SKIP_BLEND`` s, so a skip is not a velocity jump). Each skip is counted, the
skipped seconds are summed, and the ``simulation`` status is WARN ("cannot keep pace")
while it happens; the lag therefore stays bounded by
``max_lag`` plus one timer period rather than growing.

A step the solver cannot do even when retried smaller (SolverFailure), any other error of
the core, or a non-finite state: the line is reset (laid out again at the current input
time), nothing non-finite is published, the event is logged and the ``simulation`` status
is ERROR for ``ERROR_HOLD`` s.

Parameters are validated at start-up (the node refuses to start, naming the parameter)
and when set at run time (refused with the reason; the previous settings stay). Any
``scenario.<key>`` parameter overrides that key of the scenario file, e.g.
``scenario.solver.ds``; changing the scenario at run time rebuilds the line (reset).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker

from flycast_ros.config.scenario import Scenario, ScenarioError, build_simulator, load_scenario
from flycast_ros.core.rod_tip import HeldStill
from flycast_ros.core.simulation import Simulator, SolverFailure
from flycast_ros.ros import messages
from flycast_ros.ros.tip_input import AddResult, AxisMap, PoseDifferentiator, RodTipInput

HOLD_RAMP = 0.05
"""s; after the newest input, while input is missing, the rod-tip velocity ramps to zero."""

SKIP_BLEND = 0.05
"""s over which the rod-tip velocity blends into the input after a skip (overload policy)."""

ERROR_HOLD = 5.0
"""s of wall time the simulation status stays ERROR after a solver failure."""

SCENARIO_PREFIX = "scenario."

BUILTIN = {"use_sim_time", "start_type_description_service"}
"""Parameters every rclpy node has."""


class ParameterError(ValueError):
    """An invalid parameter; ``name`` is the parameter, the message says why."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(f"parameter '{name}': {reason}")
        self.name = name
        self.reason = reason


@dataclass(frozen=True)
class Settings:
    """Validated node parameters (see the module docstring and msg_configs/node.yaml)."""

    scenario_file: str = ""
    scenario_overrides: Mapping[str, Any] = field(default_factory=dict)
    twist_topic: str = "rod_tip/twist"
    pose_topic: str = "rod_tip/pose"
    pose_enabled: bool = False
    marker_topic: str = "line/marker"
    state_topic: str = "line/state"
    force_topic: str = "line/rod_tip_force"
    frame_id: str = "cast"
    input_frame_id: str = ""
    axis_forward: str = "+x"
    axis_up: str = "+z"
    publish_rate: float = 60.0
    step_budget: float = 0.6
    max_lag: float = 0.2
    max_speed: float = 80.0
    input_timeout: float = 0.25
    jump_back_threshold: float = 1.0
    out_of_plane_ratio: float = 0.5
    buffer_size: int = 20000
    input_qos_depth: int = 1000
    marker_width: float = 0.01
    tension_full_scale: float = messages.DEFAULT_TENSION_FULL_SCALE
    diagnostics_period: float = 1.0


READ_ONLY = {
    "twist_topic", "pose_topic", "pose_enabled", "marker_topic", "state_topic", "force_topic",
    "buffer_size", "input_qos_depth", "diagnostics_period",
}  # fmt: skip
"""Parameters fixed at start-up (they shape publishers, subscriptions, buffers)."""

_DESCRIPTIONS = {
    "scenario_file": "scenario YAML (line, solver, schedule); empty: the package's benchmark",
    "twist_topic": "rod-tip velocity input, geometry_msgs/TwistStamped",
    "pose_topic": "rod-tip pose input, geometry_msgs/PoseStamped (when pose_enabled)",
    "pose_enabled": "also subscribe to pose_topic and differentiate it",
    "marker_topic": "visualization_msgs/Marker output",
    "state_topic": "sensor_msgs/PointCloud2 output",
    "force_topic": "geometry_msgs/WrenchStamped output (line's pull on the rod tip)",
    "frame_id": "frame of the published line (origin at the rod tip's start)",
    "input_frame_id": "if non-empty, input in any other frame is dropped",
    "axis_forward": "input-frame axis of the cast's forward direction (+x, -y, ...)",
    "axis_up": "input-frame axis pointing up in the cast plane (+z, ...)",
    "publish_rate": "Hz, output rate (also the stepping tick)",
    "step_budget": "fraction (0, 0.95] of a tick's period spent stepping at most",
    "max_lag": "s; when the simulation lags the input by more, input time is skipped",
    "max_speed": "m/s; faster input samples are dropped",
    "input_timeout": "s without input after which the rod tip is held still",
    "jump_back_threshold": "s; a stamp jumping back by more resets the line",
    "out_of_plane_ratio": "out-of-plane speed / in-plane speed above which input is flagged",
    "buffer_size": "rod-tip samples kept at most",
    "input_qos_depth": "depth of the input subscriptions",
    "marker_width": "m, drawn line width of the marker",
    "tension_full_scale": "N, tension drawn red in the marker",
    "diagnostics_period": "s between /diagnostics messages",
}


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _number(values: Mapping[str, Any], name: str, lo: float, hi: float, lo_open: bool = True):
    value = values[name]
    if not _is_number(value) or not math.isfinite(value):
        raise ParameterError(name, f"must be a finite number, got {value!r}")
    if (value <= lo if lo_open else value < lo) or value > hi:
        raise ParameterError(
            name, f"must be in {'(' if lo_open else '['}{lo}, {hi}], got {value!r}"
        )
    return value


def default_scenario_file() -> Path:
    """The package's benchmark scenario: installed share dir, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory

        path = Path(get_package_share_directory("flycast_ros")) / "msg_configs" / "benchmark.yaml"
        if path.is_file():
            return path
    except Exception:  # noqa: BLE001 - no ament index (AMENT_PREFIX_PATH unset, not installed)
        pass
    return Path(__file__).resolve().parents[2] / "msg_configs" / "benchmark.yaml"


def resolve_scenario_file(name: str) -> Path:
    """A scenario path: empty -> the benchmark; relative -> cwd, else the package's files."""
    if not name:
        return default_scenario_file()
    path = Path(name).expanduser()
    if path.is_absolute() or path.exists():
        return path
    pkg_root = default_scenario_file().parent.parent
    return pkg_root / path if (pkg_root / path).exists() else path


def load_node_scenario(settings: Settings) -> Scenario:
    """Load and validate the scenario of ``settings``, errors as :class:`ParameterError`."""
    try:
        return load_scenario(
            resolve_scenario_file(settings.scenario_file), overrides=settings.scenario_overrides
        )
    except ScenarioError as exc:
        key = str(exc).split(":", 1)[0]
        name = SCENARIO_PREFIX + key if key in settings.scenario_overrides else "scenario_file"
        where = settings.scenario_file or "(default benchmark)"
        raise ParameterError(name, f"{exc} [scenario file {where}]") from exc


def validate_settings(values: Mapping[str, Any]) -> Settings:
    """Settings from parameter values (name -> python value); raises :class:`ParameterError`.

    ``values`` holds every known parameter plus any ``scenario.<key>`` overrides; unknown
    names are refused (a typo must not be silently ignored).
    """
    known = set(Settings.__dataclass_fields__) - {"scenario_overrides"}
    overrides = {}
    for name, value in values.items():
        if name.startswith(SCENARIO_PREFIX):
            if value is None:
                continue
            overrides[name[len(SCENARIO_PREFIX) :]] = (
                list(value) if isinstance(value, tuple | list) else value
            )
        elif name not in known and name not in BUILTIN and not name.startswith("qos_overrides."):
            raise ParameterError(name, "unknown parameter (scenario keys go under 'scenario.')")
    for name in (
        "scenario_file",
        "twist_topic",
        "pose_topic",
        "marker_topic",
        "state_topic",
        "force_topic",
        "frame_id",
        "input_frame_id",
        "axis_forward",
        "axis_up",
    ):
        if not isinstance(values[name], str):
            raise ParameterError(name, f"must be a string, got {values[name]!r}")
    for name in ("twist_topic", "marker_topic", "state_topic", "force_topic", "frame_id"):
        if not values[name].strip():
            raise ParameterError(name, "must not be empty")
    if values["pose_enabled"] and not values["pose_topic"].strip():
        raise ParameterError("pose_topic", "must not be empty when pose_enabled is true")
    if not isinstance(values["pose_enabled"], bool):
        raise ParameterError(
            "pose_enabled", f"must be true or false, got {values['pose_enabled']!r}"
        )
    try:
        AxisMap(values["axis_forward"], values["axis_up"])
    except ValueError as exc:
        name = "axis_up" if "up" in str(exc).split(" axis")[0] else "axis_forward"
        raise ParameterError(name, str(exc)) from exc
    for name, lo, hi in (("buffer_size", 2, 10_000_000), ("input_qos_depth", 1, 100_000)):
        v = values[name]
        if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
            raise ParameterError(name, f"must be an integer in [{lo}, {hi}], got {v!r}")
    floats = {
        "publish_rate": _number(values, "publish_rate", 0.0, 1000.0),
        "step_budget": _number(values, "step_budget", 0.0, 0.95),
        "max_lag": _number(values, "max_lag", 0.0, 60.0),
        "max_speed": _number(values, "max_speed", 0.0, 1e4),
        "input_timeout": _number(values, "input_timeout", 0.0, 3600.0),
        "jump_back_threshold": _number(values, "jump_back_threshold", 0.0, 1e6),
        "out_of_plane_ratio": _number(values, "out_of_plane_ratio", 0.0, 1e6, lo_open=False),
        "marker_width": _number(values, "marker_width", 0.0, 10.0),
        "tension_full_scale": _number(values, "tension_full_scale", 0.0, 1e6),
        "diagnostics_period": _number(values, "diagnostics_period", 0.0, 3600.0),
    }
    strings = {
        k: values[k] for k in known if isinstance(Settings.__dataclass_fields__[k].default, str)
    }
    return Settings(
        scenario_overrides=overrides,
        pose_enabled=values["pose_enabled"],
        buffer_size=values["buffer_size"],
        input_qos_depth=values["input_qos_depth"],
        **strings,
        **{k: float(v) for k, v in floats.items()},
    )


class _SimRodTip:
    """The rod tip as the core sees it: velocity at simulation time from the input buffer.

    ``velocity(t) = buffer.velocity(t + offset)``, except past the newest stamp while input
    is missing, where it ramps to zero over HOLD_RAMP (the rod tip held still).
    """

    def __init__(self, buffer: RodTipInput) -> None:
        self.buffer = buffer
        self.offset = 0.0  # input time of simulation time 0, s
        self.holding = False
        self._blend: tuple[float, np.ndarray] | None = None  # (sim time, velocity) of a skip

    def _input_velocity(self, t: float) -> np.ndarray:
        ti = t + self.offset
        v = self.buffer.velocity(ti)
        newest = self.buffer.newest_stamp
        if self.holding and newest is not None and ti > newest:
            v = v * max(0.0, 1.0 - (ti - newest) / HOLD_RAMP)
        return v

    def skip(self, t: float, seconds: float) -> None:
        """Skip ``seconds`` of input at simulation time ``t``; the velocity blends linearly
        from its value before the skip to the input's over SKIP_BLEND s (no jump)."""
        self._blend = (t, self.velocity(t))  # includes a blend still running
        self.offset += seconds

    def clear_blend(self) -> None:
        """Forget a skip blend (the line was reset)."""
        self._blend = None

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
class _Window:
    """Statistics of one diagnostics period."""

    wall_start: float = field(default_factory=time.monotonic)
    sim_advanced: float = 0.0
    compute: float = 0.0
    steps: int = 0
    retries: int = 0
    max_iterations: int = 0
    skips: int = 0
    skipped: float = 0.0
    received: int = 0
    dropped: int = 0
    out_of_plane: int = 0
    published: int = 0


class FlycastNode(Node):
    """The live line simulation node (see the module docstring for the rules)."""

    def __init__(self, node_name: str = "flycast_node", **kwargs: Any) -> None:
        kwargs.setdefault("allow_undeclared_parameters", True)
        kwargs.setdefault("automatically_declare_parameters_from_overrides", True)
        super().__init__(node_name, **kwargs)
        # Every parameter is declared with dynamic typing: types are checked by
        # validate_settings, which names the parameter (rclpy's own type errors would not go
        # through it, and a YAML "publish_rate: 25" must not fix the type to integer).
        for name, default in Settings().__dict__.items():
            if name == "scenario_overrides":
                continue
            value = default
            if self.has_parameter(name):  # auto-declared from a params file or -p
                value = self.get_parameter(name).value
                self.undeclare_parameter(name)
            descriptor = ParameterDescriptor(
                description=_DESCRIPTIONS.get(name, ""), dynamic_typing=True
            )
            self.declare_parameter(name, value, descriptor)
        try:
            self.settings = validate_settings(self._parameter_values())
            self.scenario = load_node_scenario(self.settings)
            self.sim: Simulator = self._build_simulator(self.scenario)
        except Exception:
            self.destroy_node()
            raise
        self.axes = AxisMap(self.settings.axis_forward, self.settings.axis_up)
        s = self.settings

        self.buffer = RodTipInput(s.buffer_size, s.max_speed, s.jump_back_threshold)
        self.rod_tip = _SimRodTip(self.buffer)
        self.poses = PoseDifferentiator()
        self.anchored = False  # a first sample has fixed simulation time 0
        self.last_receipt: float | None = None  # node-clock time of the last accepted sample
        self.receipt_offset = 0.0  # newest stamp minus its receipt time, s
        self.snapshot = self.sim.snapshot()
        self.counts = {"received": 0, "wrong_frame": 0, "zero_stamp": 0, "out_of_plane": 0,
                       "resets": 0, "solver_failures": 0, "skips": 0, "published": 0}  # fmt: skip
        self.skipped_total = 0.0
        self.peak_tip_force = 0.0  # N, largest line pull on the rod tip since start-up
        self.last_error = ""
        self.error_until = 0.0
        self.window = _Window()
        self.last_status = ""

        in_qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=s.input_qos_depth,
            reliability=ReliabilityPolicy.BEST_EFFORT,
        )  # fmt: skip
        self.inputs = [
            self.create_subscription(TwistStamped, s.twist_topic, self._on_twist, in_qos)
        ]
        if s.pose_enabled:
            self.inputs.append(
                self.create_subscription(PoseStamped, s.pose_topic, self._on_pose, in_qos)
            )
        self.pub_marker = self.create_publisher(Marker, s.marker_topic, 10)
        self.pub_state = self.create_publisher(PointCloud2, s.state_topic, 10)
        self.pub_force = self.create_publisher(WrenchStamped, s.force_topic, 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.tick_timer = self.create_timer(1.0 / s.publish_rate, self._on_tick)
        self.create_timer(s.diagnostics_period, self._on_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._pending: tuple[Settings, Scenario | None] | None = None
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self.get_logger().info(
            f"line of {self.snapshot.s[-1]:.2f} m, {self.snapshot.s.size} nodes, scenario "
            f"{resolve_scenario_file(s.scenario_file)}; waiting for {s.twist_topic}"
        )

    @staticmethod
    def _build_simulator(scenario: Scenario) -> Simulator:
        """A simulator of ``scenario``, warmed up: one step at rest, then reset, so that lazy
        imports and first-call costs of the solver do not stall the first real tick."""
        sim = build_simulator(scenario)
        try:
            sim.step(HeldStill(), None)
        except SolverFailure:
            pass
        sim.reset()
        return sim

    # ---------------------------------------------------------------- parameters
    def _parameter_values(self) -> dict[str, Any]:
        return {name: p.value for name, p in self.get_parameters_by_prefix("").items()}

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a run-time change against the current values; refuse with the reason."""
        values = self._parameter_values()
        for p in params:
            if p.name in READ_ONLY:
                return SetParametersResult(
                    successful=False, reason=f"parameter '{p.name}': read-only"
                )
            values[p.name] = p.value
        try:
            settings = validate_settings(values)
            scenario = None
            if (settings.scenario_file, dict(settings.scenario_overrides)) != (
                self.settings.scenario_file,
                dict(self.settings.scenario_overrides),
            ):
                scenario = load_node_scenario(settings)
        except ParameterError as exc:
            self.get_logger().warning(f"refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = (settings, scenario)
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        """Apply settings validated by :meth:`_on_set_parameters`."""
        if self._pending is None:
            return
        settings, scenario = self._pending
        self._pending = None
        old = self.settings
        self.settings = settings
        self.axes = AxisMap(settings.axis_forward, settings.axis_up)
        self.buffer.max_speed = settings.max_speed
        self.buffer.jump_back_threshold = settings.jump_back_threshold
        if settings.publish_rate != old.publish_rate:
            self.destroy_timer(self.tick_timer)
            self.tick_timer = self.create_timer(1.0 / settings.publish_rate, self._on_tick)
        if scenario is not None:
            self.scenario = scenario
            self.sim = self._build_simulator(scenario)
            self._reset_line("scenario changed")
        self.get_logger().info("parameters set: " + ", ".join(p.name for p in params))

    # ---------------------------------------------------------------- input
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _stamp(self, header: Header, now: float) -> float:
        t = header.stamp.sec + header.stamp.nanosec * 1e-9
        if t == 0.0:
            self.counts["zero_stamp"] += 1
            return now
        return t

    def _frame_ok(self, header: Header) -> bool:
        want = self.settings.input_frame_id
        if want and header.frame_id != want:
            self.counts["wrong_frame"] += 1
            self.window.dropped += 1
            return False
        return True

    def _on_twist(self, msg: TwistStamped) -> None:
        """Store one rod-tip velocity sample (cheap: no physics here)."""
        now = self._now()
        self.counts["received"] += 1
        self.window.received += 1
        if not self._frame_ok(msg.header):
            return
        lin = msg.twist.linear
        fwd, up, out = self.axes.to_plane((lin.x, lin.y, lin.z))
        if math.isfinite(out) and abs(out) > max(
            0.5, self.settings.out_of_plane_ratio * math.hypot(fwd, up)
        ):
            self.counts["out_of_plane"] += 1
            self.window.out_of_plane += 1
        self._add_sample(self._stamp(msg.header, now), fwd, up, now)

    def _on_pose(self, msg: PoseStamped) -> None:
        """Differentiate one rod-tip pose into a velocity sample."""
        now = self._now()
        self.counts["received"] += 1
        self.window.received += 1
        if not self._frame_ok(msg.header):
            return
        p = msg.pose.position
        fwd, up, _ = self.axes.to_plane((p.x, p.y, p.z))
        sample = self.poses.add(self._stamp(msg.header, now), fwd, up)
        if sample is not None:
            self._add_sample(*sample, now)

    def _add_sample(self, t: float, vx: float, vz: float, now: float) -> None:
        result = self.buffer.add(t, vx, vz)
        if result is AddResult.JUMP_BACK:
            self.get_logger().warning(
                f"input time jumped back by {self.buffer.newest_stamp - t:.3f} s: line reset"
            )
            self._reset_line("input time jumped back")
            result = self.buffer.add(t, vx, vz)
        if result is not AddResult.ACCEPTED:
            self.window.dropped += 1
            return
        if not self.anchored:
            self.anchored = True
            self.rod_tip.offset = t
        self.last_receipt = now
        self.receipt_offset = t - now

    def _reset_line(self, why: str) -> None:
        """Lay the line out at rest; the next input sample starts simulation time again."""
        self.sim.reset()
        self.buffer.clear()
        self.poses.reset()
        self.anchored = False
        self.rod_tip.holding = False
        self.rod_tip.clear_blend()
        self.snapshot = self.sim.snapshot()
        self.counts["resets"] += 1
        self.get_logger().info(f"line reset ({why})")

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._reset_line("~/reset service")
        response.success = True
        response.message = "line laid out again; waiting for rod-tip input"
        return response

    # ---------------------------------------------------------------- stepping
    def _target_input_time(self, now: float) -> float | None:
        """Input time the simulation should reach now (None before any input)."""
        newest = self.buffer.newest_stamp
        if not self.anchored or newest is None or self.last_receipt is None:
            return None
        if now < self.last_receipt:  # the clock went back (/clock reset)
            self.last_receipt = now
        self.rod_tip.holding = now - self.last_receipt > self.settings.input_timeout
        if self.rod_tip.holding:
            return max(newest, now + self.receipt_offset)
        return newest

    def _drain_inputs(self) -> None:
        """Take every input message already queued, before stepping.

        The executor takes one message per subscription per wait; when a tick lasts longer
        than the timer period, the timer is ready again at once and input would be taken at
        the tick rate only, hidden in the queue: the node would fall behind the input
        without seeing it. Draining here keeps "newest stamp" (lag, overload policy) true.
        Uses ``Subscription.handle.take_message`` as rclpy's executor does; without it
        (another rclpy) the executor's own delivery remains.
        """
        for sub in self.inputs:
            try:
                with sub.handle:
                    for _ in range(self.settings.input_qos_depth):
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                        if taken is None:
                            break
                        sub.callback(taken[0])
            except AttributeError:
                return

    def _on_tick(self) -> None:
        """Step toward the newest input within the wall-time budget, then publish."""
        s = self.settings
        self._drain_inputs()
        now = self._now()
        target_input = self._target_input_time(now)
        if target_input is not None:
            self._advance(
                target_input - self.rod_tip.offset,
                time.perf_counter() + s.step_budget / s.publish_rate,
            )
        self._publish()

    def _advance(self, target: float, deadline: float) -> None:
        sim, w = self.sim, self.window
        lag = target - sim.time
        # Holding, the target jumps ahead by input_timeout when the gap is noticed: that part
        # is caught up by stepping, not skipped.
        allowed = self.settings.max_lag + (
            self.settings.input_timeout if self.rod_tip.holding else 0
        )
        if lag > allowed:  # overload policy: skip input (module docstring)
            self.rod_tip.skip(sim.time, lag)
            self.counts["skips"] += 1
            self.skipped_total += lag
            w.skips += 1
            w.skipped += lag
            self.get_logger().warning(
                f"cannot keep pace: {lag:.3f} s behind the input at simulated {sim.time:.3f} s, "
                "skipped to the newest input",
                throttle_duration_sec=1.0,
            )
            target = sim.time
        t0, wall0 = sim.time, time.perf_counter()
        try:
            while time.perf_counter() < deadline:
                # Only whole steps of the schedule: a step cut short to end exactly on the
                # newest stamp costs as much as a full one (and keeps an adaptive schedule
                # from growing its step), so the simulation waits for input to cover it.
                if sim.time + self._next_dt() > target + 1e-9:
                    break
                report = sim.step(self.rod_tip, target)
                w.steps += 1
                w.retries += report.retries
                w.max_iterations = max(w.max_iterations, report.iterations)
            snap = sim.snapshot()
            if not messages.snapshot_is_finite(snap):
                raise FloatingPointError("the solver produced a non-finite line state")
        except Exception as exc:  # noqa: BLE001 - any core failure: reset, never crash
            self._solver_failed(exc)
            return
        finally:
            w.compute += time.perf_counter() - wall0
        w.sim_advanced += sim.time - t0
        self.rod_tip.expire_blend(sim.time)
        self.snapshot = snap
        self.peak_tip_force = max(self.peak_tip_force, float(np.hypot(*snap.rod_tip_force)))
        self.buffer.discard_before(sim.time + self.rod_tip.offset)

    def _next_dt(self) -> float:
        """Size (s) of the simulator's next scheduled step."""
        return float(self.sim.schedule.propose(self.sim.time, self.rod_tip))

    def _solver_failed(self, exc: Exception) -> None:
        input_time = self.sim.time + self.rod_tip.offset
        self.counts["solver_failures"] += 1
        self.last_error = f"{type(exc).__name__}: {exc}"
        self.error_until = time.monotonic() + ERROR_HOLD
        self.get_logger().error(
            f"solver failure at input time {input_time:.3f} s, line reset: {self.last_error}"
        )
        keep = self.buffer.newest_stamp is not None
        self.sim.reset()
        self.snapshot = self.sim.snapshot()
        self.counts["resets"] += 1
        # continue from the newest input with the line laid out again
        self.rod_tip.offset = self.buffer.newest_stamp if keep else 0.0
        self.rod_tip.clear_blend()
        self.buffer.discard_before(self.rod_tip.offset)

    # ---------------------------------------------------------------- output
    def _header(self) -> Header:
        if self.anchored:
            t = self.sim.time + self.rod_tip.offset
        else:
            t = self._now()
        ns = max(0, int(round(t * 1e9)))
        header = Header(frame_id=self.settings.frame_id)
        header.stamp.sec, header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
        return header

    def _publish(self) -> None:
        if not self.context.ok():  # shutting down (SIGINT): publishers are gone
            return
        snap, s = self.snapshot, self.settings
        if not messages.snapshot_is_finite(snap):  # never reached: states are checked on commit
            return
        header = self._header()
        self.pub_marker.publish(
            messages.line_marker(
                snap, header, self.axes, width=s.marker_width, full_scale=s.tension_full_scale
            )
        )
        self.pub_state.publish(messages.line_state_cloud(snap, header, self.axes))
        self.pub_force.publish(messages.rod_tip_wrench(snap, header, self.axes))
        self.counts["published"] += 1
        self.window.published += 1

    def simulation_status(self, now_wall: float) -> tuple[bytes, str, dict[str, Any]]:
        """Level, message and values of the ``simulation`` diagnostics status."""
        w = self.window
        wall = max(now_wall - w.wall_start, 1e-9)
        newest = self.buffer.newest_stamp
        input_time = self.sim.time + self.rod_tip.offset
        lag = (newest - input_time) if (self.anchored and newest is not None) else 0.0
        if time.monotonic() < self.error_until:
            level, msg = DiagnosticStatus.ERROR, f"solver failure, line reset: {self.last_error}"
        elif w.skips:
            level, msg = (
                DiagnosticStatus.WARN,
                (f"cannot keep pace: skipped {w.skipped:.3f} s of input in {w.skips} jumps"),
            )
        elif not self.anchored:
            level, msg = DiagnosticStatus.OK, "waiting for rod-tip input; line at rest"
        elif self.rod_tip.holding:
            level, msg = DiagnosticStatus.WARN, "no input: rod tip held still"
        else:
            level, msg = DiagnosticStatus.OK, "following input"
        values = {
            "real_time_factor": w.sim_advanced / wall,
            "solver_speed": w.sim_advanced / w.compute if w.compute > 0 else 0.0,
            "compute_load": w.compute / wall,
            "lag": max(lag, 0.0),
            "sim_time": self.sim.time,
            "input_time": input_time if self.anchored else 0.0,
            "dt": float(self.snapshot.dt),
            "iterations": int(self.snapshot.iterations),
            "max_iterations": w.max_iterations,
            "steps": w.steps,
            "retries": w.retries,
            "skips": self.counts["skips"],
            "skipped_input": self.skipped_total,
            "solver_failures": self.counts["solver_failures"],
            "resets": self.counts["resets"],
            "published": self.counts["published"],
            "publish_rate": w.published / wall,
            "nodes": int(self.snapshot.s.size),
            "rod_tip_force": float(np.hypot(*self.snapshot.rod_tip_force)),
            "peak_rod_tip_force": self.peak_tip_force,
            "last_error": self.last_error,
        }
        return level, msg, values

    def input_status(self, now_wall: float) -> tuple[bytes, str, dict[str, Any]]:
        """Level, message and values of the ``input`` diagnostics status."""
        w, c = self.window, self.buffer.counters
        wall = max(now_wall - w.wall_start, 1e-9)
        if w.dropped:
            level, msg = DiagnosticStatus.WARN, f"dropped {w.dropped} input samples"
        elif w.out_of_plane:
            level, msg = (
                DiagnosticStatus.WARN,
                f"{w.out_of_plane} samples far out of the cast plane",
            )
        elif self.rod_tip.holding:
            level, msg = DiagnosticStatus.WARN, "input timed out"
        elif not self.anchored:
            level, msg = DiagnosticStatus.OK, "no input yet"
        else:
            level, msg = DiagnosticStatus.OK, "receiving"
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
            "last_input_age": (self._now() - self.last_receipt) if self.last_receipt else -1.0,
        }
        return level, msg, values

    def summary(self) -> str:
        """One line of totals, logged at exit."""
        c = self.buffer.counters
        return (
            f"received {self.counts['received']} input messages ({c.accepted} accepted, "
            f"{c.dropped} dropped), published {self.counts['published']} line states, "
            f"simulated {self.sim.time:.3f} s, skipped {self.skipped_total:.3f} s of input, "
            f"peak rod-tip force {self.peak_tip_force:.4g} N, "
            f"{self.counts['solver_failures']} solver failures, {self.counts['resets']} resets"
        )

    def _on_diagnostics(self) -> None:
        now_wall = time.monotonic()
        name = self.get_name()
        statuses = []
        for what, (level, msg, values) in (
            ("simulation", self.simulation_status(now_wall)),
            ("input", self.input_status(now_wall)),
        ):
            statuses.append(messages.diagnostic_status(f"{name}: {what}", level, msg, values))
        self.pub_diag.publish(messages.diagnostics_array(self._header(), statuses))
        summary = statuses[0].message
        if summary != self.last_status:
            self.get_logger().info(summary)
            self.last_status = summary
        self.window = _Window(wall_start=now_wall)


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM; exit status 0, or 2 on invalid parameters."""
    rclpy.init(args=args)
    try:
        node = FlycastNode()
    except ParameterError as exc:
        print(f"flycast_node: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # a callback was cut short by the shutdown itself (e.g. publishing on a dead context)
    finally:
        if rclpy.ok():
            node.get_logger().info(node.summary())
        else:  # after SIGINT/SIGTERM the context (and /rosout) is gone: console only
            print(f"[flycast_node] {node.summary()}", file=sys.stderr)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
