"""flycast_node: live rod-tip twist in, simulated fly line out, in real time.

Wiring only: parameters are :mod:`flycast_ros.ros.params`; the input, stepping, overload
and fault rules :mod:`flycast_ros.live` (the core does the physics, in a worker process of
its own unless ``solver_process`` is false); message layouts :mod:`flycast_ros.ros.messages`;
the rerun recording :mod:`flycast_ros.viz.rerun_log`.

Topics (names are parameters)
-----------------------------
* in  ``rod_tip/twist`` geometry_msgs/TwistStamped, best-effort subscription (matches
  best-effort and reliable publishers), depth ``input_qos_depth``; the standard
  ``qos_overrides./rod_tip/twist.subscription.*`` parameters change it at start-up (reliable
  input from a reliable publisher is lossless).
* in  ``rod_tip/pose`` geometry_msgs/PoseStamped when ``pose_enabled``: positions
  differentiated to velocities (midpoint first differences).
* out ``line/marker`` visualization_msgs/Marker LINE_STRIP coloured by tension,
  ``line/state`` sensor_msgs/PointCloud2 (x, y, z, s, tension, shear, curvature),
  ``line/rod_tip_force`` geometry_msgs/WrenchStamped, all with one stamp and frame
  ``frame_id``, for every new line state, at most ``publish_rate`` a second (reliable,
  transient-local: a late subscriber asking for it gets the newest ones); ``line/loop``
  std_msgs/Float64MultiArray, the loop metrics of the same line state
  (``messages.LOOP_FIELDS``); ``/diagnostics`` diagnostic_msgs/DiagnosticArray every
  ``diagnostics_period`` s.
* service ``~/reset`` std_srvs/Trigger: lay the line out again and wait for new input.
* rerun: ``rerun_sink`` (e.g. ``rrd:out/flycast.rrd``) records the line at ``rerun_rate``
  frames per simulated second; the recording is flushed and closed on exit (SIGINT/SIGTERM).

Frames and time
---------------
The cast plane is the x-z plane of the input's frame (``axis_forward`` / ``axis_up`` choose
other axes). The published line is in ``frame_id``, whose origin is the rod tip's position
when the input started and whose axes are those of the input frame (a static transform
places it in the world). Time is the input's header stamps (rules: :mod:`flycast_ros.live`).
With ``use_sim_time`` the node's clock (timers, time-outs, stamps of unstamped input) is
/clock.

Executor and input
------------------
Single-threaded; every callback is short. The input subscriptions are raw, in a callback
group no executor runs (mechanics: :mod:`flycast_ros.ros.drain`): the executor's work per
message would crowd out the stepping under a flood of input. Instead a timer takes
what is queued, ``INPUT_TICKS`` times per publish period when the solver steps in its own
process (so input reaches it within a few ms), else once per tick before the tick steps:

* for at most ``DRAIN_SHARE`` of the timer's period; what is left stays queued for the next
  call, and a full KEEP_LAST queue (``input_qos_depth``) drops its oldest messages;
* reading only the stamp, frame and vector of each message, with its time of receipt from
  the middleware (the node clock at receipt; with ``use_sim_time``: /clock less the
  message's wall-clock age), so unstamped input keeps its spacing although taken in batches;
* flood rule: a sample stamped less than ``MIN_SPACING`` (0.25 ms) after the last kept one of
  its topic is shed and counted (``shed``) before the input rules: at most 4 kHz of input is
  used (the core interpolates the samples at its steps); 500 Hz to 2 kHz is never shed.

Input is also taken before a reset (``~/reset``, a scenario change): what was received
before it belongs to the line before it. Services (``~/reset``, parameters) are answered
between timer callbacks, never behind queued input.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64MultiArray, Int32
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker

from flycast_ros.config.scenario import Scenario, build_model
from flycast_ros.config.schema import Key
from flycast_ros.core import configure_numba
from flycast_ros.core.solvers.collocation import DISCRETISATIONS
from flycast_ros.live.driver import LiveDriver, Output
from flycast_ros.live.tip_input import Shedder
from flycast_ros.live.worker import InlineStepper, WorkerStepper, make_stepper
from flycast_ros.ros import messages
from flycast_ros.ros.drain import (
    StampedVector,
    TakenByTick,
    decode_stamped_vector,
    take_queued,
)
from flycast_ros.ros.params import (
    PARAMETER_KEYS,
    SCENARIO_PREFIX,
    ParameterError,
    Settings,
    help_text,
    load_node_scenario,
    open_recorder,
    override_unset,
    resolve_scenario_file,
    validate_change,
    validate_settings,
)

DRAIN_SHARE = 0.25
"""Share of the input timer's period spent at most taking queued input."""

INPUT_TICKS = 4
"""Input takes per publish period when the solver steps in its own process."""


def _twist_linear(msg: TwistStamped) -> Any:
    return msg.twist.linear


def _pose_position(msg: PoseStamped) -> Any:
    return msg.pose.position


def _descriptor(key: Key, scenario: bool) -> ParameterDescriptor:
    """The ROS descriptor of a parameter: its description with unit and range, the range as
    ``FloatingPointRange`` / ``IntegerRange`` (closed: an open end is said in
    ``additional_constraints`` and refused by the node's validation), read-only. A scenario
    override (``scenario``) is dynamically typed: unset (None) until given."""
    unit = f"; unit: {key.unit}" if key.unit else ""
    meaning = (f"overrides {key.name} of the scenario file (unset or null: the file's value): "
               if scenario else "")  # fmt: skip
    descriptor = ParameterDescriptor(
        description=f"{meaning}{key.description} ({key.type_name}{unit})",
        additional_constraints=key.range_text, read_only=key.read_only,
        dynamic_typing=scenario,
    )  # fmt: skip
    bounds = key.bounds
    if bounds is not None and key.type is float:
        low = -math.inf if bounds.low is None else bounds.low
        high = math.inf if bounds.high is None else bounds.high
        descriptor.floating_point_range = [FloatingPointRange(from_value=low, to_value=high)]
    elif bounds is not None and key.type is int:
        low = -(2**63) if bounds.low is None else math.floor(bounds.low) + bounds.low_open
        high = 2**63 - 1 if bounds.high is None else math.ceil(bounds.high) - bounds.high_open
        descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
    return descriptor


def _nodes(scenario: Scenario) -> int:
    """The unknowns' nodes of the scenario's line (Hermite-Simpson: every other point)."""
    points = build_model(scenario).grid.s.size
    return DISCRETISATIONS[scenario.get("solver.discretisation")].n_nodes(points)


class FlycastNode(Node):
    """The live line simulation node (see the module docstring)."""

    def __init__(self, node_name: str = "flycast_node", **kwargs: Any) -> None:
        kwargs.setdefault("allow_undeclared_parameters", True)
        kwargs.setdefault("automatically_declare_parameters_from_overrides", True)
        super().__init__(node_name, **kwargs)
        self.recorder = None
        self.live: LiveDriver | None = None
        try:
            self.settings = s = self._declare_parameters()
            self.scenario = load_node_scenario(s)
            self.live = LiveDriver(self._stepper(self.scenario), s, _nodes(self.scenario),
                                   self.get_logger())  # fmt: skip
            self.recorder = self.live.recorder = open_recorder(
                s, f"{node_name}: {self.scenario.name}"
            )
            self._wire(s)
        except BaseException:  # a half-made node stops its worker and closes its recording
            self.destroy_node()
            raise
        snap = self.live.snapshot
        where = "in a worker process" if s.solver_process else "in the node's thread"
        self.get_logger().info(
            f"line of {snap.s[-1]:.2f} m, {snap.s.size} points, scenario "
            f"{resolve_scenario_file(s.scenario_file)}, stepping {where}, rerun "
            f"{s.rerun_sink!r}; waiting for {s.twist_topic}"
        )

    def _wire(self, s: Settings) -> None:
        """Subscriptions, publishers, the service, timers and parameter callbacks."""
        self.last_status = ""

        in_qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=s.input_qos_depth,
            reliability=ReliabilityPolicy.BEST_EFFORT,
        )  # fmt: skip
        taken_by_tick = TakenByTick()  # not run by the executor: see the module docstring
        # qos_overrides.<topic>.subscription.{reliability,depth,...} parameters, read at
        # start-up: e.g. reliable input from a reliable publisher (flycast_play), lossless
        overridable = QoSOverridingOptions.with_default_policies()
        self.inputs = [
            self.create_subscription(
                TwistStamped, s.twist_topic, self._on_twist, in_qos,
                callback_group=taken_by_tick, raw=True, qos_overriding_options=overridable,
            )
        ]  # fmt: skip
        if s.pose_enabled:
            self.inputs.append(
                self.create_subscription(
                    PoseStamped, s.pose_topic, self._on_pose, in_qos,
                    callback_group=taken_by_tick, raw=True, qos_overriding_options=overridable,
                )
            )  # fmt: skip
        self.clock_minus_wall = 0.0  # s, node clock minus system clock at the last take
        self.shedders = {"twist": Shedder(), "pose": Shedder()}
        self.input_counts = {"undecodable": 0, "input_left_queued": 0}
        self.input_window = {"shed": 0}  # this diagnostics period
        # Each line state is published once: a subscriber that comes late (RViz opened after
        # the cast, a recorder) asks for transient-local durability to get the newest ones.
        line_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)  # fmt: skip
        self.pub_marker = self.create_publisher(Marker, s.marker_topic, line_qos)
        self.pub_state = self.create_publisher(PointCloud2, s.state_topic, line_qos)
        self.pub_force = self.create_publisher(WrenchStamped, s.force_topic, line_qos)
        self.pub_loop = self.create_publisher(Float64MultiArray, s.loop_topic, line_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # The input handshake (flycast_play waits for it): how many publishers the twist
        # subscription has matched, latched on <twist topic>/publishers, sent when it changes.
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)  # fmt: skip
        self.pub_matched = self.create_publisher(Int32, s.twist_topic + "/publishers", latched)
        self.matched_publishers = -1
        self.create_service(Trigger, "~/reset", self._on_reset)
        self._make_timers()
        self.create_timer(s.diagnostics_period, self._on_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._pending: tuple[Settings, Scenario | None] | None = None
        self.add_post_set_parameters_callback(self._after_set_parameters)

    def _stepper(self, scenario: Scenario) -> InlineStepper | WorkerStepper:
        s = self.settings
        return make_stepper(s.solver_process, scenario, s.max_lag, s.buffer_size,
                            s.solver_timeout, self.get_logger())  # fmt: skip

    def _make_timers(self) -> None:
        """The tick at ``publish_rate``, and with a worker the input timer, INPUT_TICKS as often."""
        rate = self.settings.publish_rate
        self.tick_timer = self.create_timer(1.0 / rate, self._on_tick)
        self.input_timer = None
        if self.settings.solver_process:
            self.input_timer = self.create_timer(1.0 / (INPUT_TICKS * rate), self._on_input)

    # ---------------------------------------------------------------- parameters
    def _declare_parameters(self) -> Settings:
        """Declare the node's parameters with their descriptors (typed, ranges, read-only) and
        every scenario key as ``scenario.<key>``, unset unless given (an unset key keeps the
        scenario file's value); the settings of the values given, validated first so that a
        bad one is refused naming it, not by rclpy's type check."""
        given = self._parameter_values()  # auto-declared from a params file, -p, overrides
        settings = validate_settings(given)
        declared = []
        for name, key in PARAMETER_KEYS.items():
            scenario = name.startswith(SCENARIO_PREFIX)
            value = given.get(name, None if scenario else key.default)
            if scenario and override_unset(value):
                value = None  # declared unset: the file's value
            if self.has_parameter(name):
                self.undeclare_parameter(name)
            declared.append((name, key.typed(value), _descriptor(key, scenario)))
        self.declare_parameters("", declared, ignore_override=True)
        self.add_pre_set_parameters_callback(self._typed_parameters)
        return settings

    @staticmethod
    def _typed_parameters(params: list[Parameter]) -> list[Parameter]:
        """Before a run-time change: a number set as another kind than its key's (an integer
        for a float parameter) as the key's type, so that rclpy's type and range checks hold."""
        out = []
        for p in params:
            key = PARAMETER_KEYS.get(p.name)
            value = p.value if key is None else key.typed(p.value)
            out.append(p if value is p.value else Parameter(p.name, value=value))
        return out

    def _parameter_values(self) -> dict[str, Any]:
        return {name: p.value for name, p in self.get_parameters_by_prefix("").items()}

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a run-time change against the current values; refuse with the reason."""
        try:
            self._pending = validate_change(
                self._parameter_values(), {p.name: p.value for p in params}, self.settings
            )
        except ParameterError as exc:
            self.get_logger().warning(f"refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        """Apply settings validated by :meth:`_on_set_parameters`."""
        if self._pending is None:
            return
        settings, scenario = self._pending
        self._pending = None
        old, self.settings = self.settings, settings
        self.live.configure(settings)
        if self.recorder is not None:
            self.recorder.rate = settings.rerun_rate
        if settings.publish_rate != old.publish_rate:
            for timer in (self.tick_timer, self.input_timer):
                if timer is not None:
                    self.destroy_timer(timer)
            self._make_timers()
        if scenario is not None:
            self.scenario = scenario
            self._take_input()  # received before the change: for the line before it
            self.live.replace_stepper(self._stepper(scenario), _nodes(scenario))
        self.get_logger().info("parameters set: " + ", ".join(p.name for p in params))

    # ---------------------------------------------------------------- input
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _receipt(self, info: dict[str, Any]) -> float:
        """Node-clock time (s) at which the middleware received a message."""
        received = info.get("received_timestamp", 0)
        return received * 1e-9 + self.clock_minus_wall if received else self._now()

    def _decoded(
        self, raw: bytes, msg_type: type, vector: Callable[[Any], Any], shedder: Shedder
    ) -> StampedVector | None:
        """Stamp, frame and vector of a raw message; None when undecodable or shed."""
        decoded = decode_stamped_vector(raw, msg_type, vector)
        if decoded is None:
            self.input_counts["undecodable"] += 1
        elif not shedder.keep(decoded[0]):
            self.input_window["shed"] += 1
            return None
        return decoded

    def _on_twist(self, raw: bytes, info: dict[str, Any]) -> None:
        """Store one rod-tip velocity sample (no physics here)."""
        decoded = self._decoded(raw, TwistStamped, _twist_linear, self.shedders["twist"])
        if decoded is not None:
            self.live.offer_twist(*decoded, self._receipt(info))

    def _on_pose(self, raw: bytes, info: dict[str, Any]) -> None:
        """Store one rod-tip position, differentiated into a velocity sample."""
        decoded = self._decoded(raw, PoseStamped, _pose_position, self.shedders["pose"])
        if decoded is not None:
            self.live.offer_pose(*decoded, self._receipt(info))

    def _take_input(self, period: float | None = None) -> None:
        """Take the queued input (module docstring) for at most DRAIN_SHARE of ``period``
        (s; the tick's by default)."""
        s, start = self.settings, time.perf_counter()
        # without /clock the node clock is the system clock, which stamps receipts
        clock = self.get_clock()
        self.clock_minus_wall = self._now() - time.time() if clock.ros_time_is_active else 0.0
        period = 1.0 / s.publish_rate if period is None else period
        if take_queued(self.inputs, s.input_qos_depth, start + DRAIN_SHARE * period):
            self.input_counts["input_left_queued"] += 1

    def _on_input(self) -> None:
        """Take the queued input and hand it to the worker at once (no physics here)."""
        self._take_input(1.0 / (INPUT_TICKS * self.settings.publish_rate))
        self.live.send(self._now())

    def _report_matched(self) -> None:
        """Publish the twist subscription's matched publishers when their number changed."""
        count = self.inputs[0].get_publisher_count()
        if count != self.matched_publishers:
            self.matched_publishers = count
            self.pub_matched.publish(Int32(data=count))

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._take_input()  # what was received before the reset belongs to the line before it
        self.live.reset("~/reset service")
        response.success = True
        response.message = "line laid out again; waiting for rod-tip input"
        return response

    # ---------------------------------------------------------------- output
    def _on_tick(self) -> None:
        """Take the queued input, let the stepper step (in the node's thread: until
        ``step_budget`` of the period has passed since the tick's start, so that a flood
        shortens the stepping rather than stretching the tick), publish a new line state."""
        s, start = self.settings, time.perf_counter()
        self._report_matched()
        self._take_input()
        out = self.live.tick(self._now(), start + s.step_budget / s.publish_rate)
        if out is not None and self.context.ok():  # shutting down (SIGINT): publishers gone
            self._publish(out)

    def _publish(self, out: Output) -> None:
        s, snap, axes = self.settings, out.snapshot, self.live.intake.axes
        header = messages.header(out.stamp, s.frame_id)
        self.pub_marker.publish(
            messages.line_marker(
                snap, header, axes, width=s.marker_width, full_scale=s.tension_full_scale
            )
        )
        self.pub_state.publish(messages.line_state_cloud(snap, header, axes))
        self.pub_force.publish(messages.rod_tip_wrench(snap, header, axes))
        self.pub_loop.publish(
            messages.loop_metrics(out.stamp, out.loop, out.forward_speed, out.turnover_time)
        )
        self.live.published(out)

    def statuses(self, now: float) -> list[tuple[str, tuple[bytes, str, dict[str, Any]]]]:
        """The ``simulation`` and ``input`` statuses at node-clock time ``now`` (s), with the
        node's own input counts, for the period since the last call; the next one starts."""
        extra = {**self.input_counts, "shed": sum(sh.shed for sh in self.shedders.values()),
                 "shed_window": self.input_window["shed"]}  # fmt: skip
        self.input_window = dict.fromkeys(self.input_window, 0)
        return self.live.statuses(now, extra)

    def _on_diagnostics(self) -> None:
        now = self._now()
        name = self.get_name()
        statuses = [messages.diagnostic_status(f"{name}: {what}", *status)
                    for what, status in self.statuses(now)]  # fmt: skip
        stamp = self.live.intake.target(now)
        self.pub_diag.publish(
            messages.diagnostics_array(
                messages.header(stamp if stamp is not None else now, self.settings.frame_id),
                statuses,
            )
        )
        if statuses[0].message != self.last_status:
            self.get_logger().info(statuses[0].message)
            self.last_status = statuses[0].message

    def destroy_node(self) -> None:
        """Stop the solver's worker, flush and close the rerun recording (complete and
        readable after this), then destroy the node."""
        if self.live is not None:
            self.live.close()
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM, then end the process: exit status 0, or 2 on
    invalid parameters; with ``-h`` / ``--help`` print the usage and parameters and return 0
    without starting ROS."""
    if {"-h", "--help"} & set(remove_ros_args(sys.argv if args is None else args)):
        print(help_text())  # before ROS starts
        return 0
    configure_numba()
    rclpy.init(args=args)
    try:
        node = FlycastNode()
    except ParameterError as exc:
        print(f"flycast_node: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    except Exception:
        if rclpy.ok():
            raise
        print("[flycast_node] stopped while starting", file=sys.stderr)  # SIGINT/SIGTERM
        return 0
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
            node.get_logger().info(node.live.summary())
        else:  # after SIGINT/SIGTERM the context (and /rosout) is gone: console only
            print(f"[flycast_node] {node.live.summary()}", file=sys.stderr)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    # Everything the node owns is closed: leave without the interpreter's teardown, which
    # (unloading numba and the ROS libraries) takes about a second of a 2 s SIGINT budget.
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    sys.exit(main())
