"""flycast_node: live rod-tip twist in, simulated fly line out, in real time.

Wiring only: parameters are :mod:`flycast_ros.ros.params`, the input, stepping, overload
and fault rules :mod:`flycast_ros.live.cast` (the core does the physics), message layouts
:mod:`flycast_ros.ros.messages`, the rerun recording :mod:`flycast_ros.viz.rerun_log`.

Topics (names are parameters)
-----------------------------
* in  ``rod_tip/twist`` geometry_msgs/TwistStamped, best-effort subscription (matches
  best-effort and reliable publishers), depth ``input_qos_depth``.
* in  ``rod_tip/pose`` geometry_msgs/PoseStamped when ``pose_enabled``: positions
  differentiated to velocities (midpoint first differences).
* out ``line/marker`` visualization_msgs/Marker LINE_STRIP coloured by tension,
  ``line/state`` sensor_msgs/PointCloud2 (x, y, z, s, tension, shear, curvature),
  ``line/rod_tip_force`` geometry_msgs/WrenchStamped, all at ``publish_rate`` with one stamp
  and frame ``frame_id``; ``line/loop`` std_msgs/Float64MultiArray, the loop metrics of the
  same line state (``messages.LOOP_FIELDS``); ``/diagnostics``
  diagnostic_msgs/DiagnosticArray every ``diagnostics_period`` s.
* service ``~/reset`` std_srvs/Trigger: lay the line out again and wait for new input.
* rerun: ``rerun_sink`` (e.g. ``rrd:out/flycast.rrd``) records the line at ``rerun_rate``
  frames per simulated second; the recording is flushed and closed on exit (SIGINT/SIGTERM).

Frames and time
---------------
The cast plane is the x-z plane of the input's frame (``axis_forward`` / ``axis_up`` choose
other axes). The published line is in ``frame_id``, whose origin is the rod tip's position
when the input started and whose axes are those of the input frame (a static transform
places it in the world). Time is the input's header stamps (rules: :mod:`flycast_ros.live.cast`).
With ``use_sim_time`` the node's clock (timers, time-outs, stamps of unstamped input) is
/clock.

Executor
--------
Single-threaded. One timer at ``publish_rate`` steps (for at most ``step_budget`` of its
period) and publishes. Every callback is short (input callbacks only store a sample; the
tick is bounded by its budget; one solver step is the longest non-interruptible piece), the
simulator is not thread-safe, and under the GIL more threads would not step faster. Input
arriving during a tick waits in the subscription queue, and each tick first takes what is
queued, for at most ``DRAIN_SHARE`` of its period (:func:`flycast_ros.ros.drain.drain_queued`),
so the simulation knows the newest input even when ticks are longer than their period, and
a flood of input cannot take the time of the stepping and publishing.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker

from flycast_ros.config.scenario import Scenario, build_simulator
from flycast_ros.live.cast import LiveCast, Output, warmed_up
from flycast_ros.ros import messages
from flycast_ros.ros.drain import drain_queued
from flycast_ros.ros.params import (
    DESCRIPTIONS,
    ParameterError,
    Settings,
    load_node_scenario,
    open_recorder,
    resolve_scenario_file,
    validate_change,
    validate_settings,
)

DRAIN_SHARE = 0.25
"""Share of a tick's period spent at most taking queued input before stepping."""


class FlycastNode(Node):
    """The live line simulation node (see the module docstring)."""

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
            descriptor = ParameterDescriptor(description=DESCRIPTIONS[name], dynamic_typing=True)
            self.declare_parameter(name, value, descriptor)
        self.recorder = None
        try:
            self.settings = s = validate_settings(self._parameter_values())
            self.scenario = load_node_scenario(s)
            sim = warmed_up(build_simulator(self.scenario))
            self.recorder = open_recorder(s, f"{node_name}: {self.scenario.name}")
        except Exception:
            self.destroy_node()
            raise
        self.live = LiveCast(sim, s, self.get_logger(), self.recorder)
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
        self.pub_loop = self.create_publisher(Float64MultiArray, s.loop_topic, 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.tick_timer = self.create_timer(1.0 / s.publish_rate, self._on_tick)
        self.create_timer(s.diagnostics_period, self._on_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._pending: tuple[Settings, Scenario | None] | None = None
        self.add_post_set_parameters_callback(self._after_set_parameters)
        snap = self.live.snapshot
        self.get_logger().info(
            f"line of {snap.s[-1]:.2f} m, {snap.s.size} nodes, scenario "
            f"{resolve_scenario_file(s.scenario_file)}, rerun {s.rerun_sink!r}; "
            f"waiting for {s.twist_topic}"
        )

    # ---------------------------------------------------------------- parameters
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
            self.destroy_timer(self.tick_timer)
            self.tick_timer = self.create_timer(1.0 / settings.publish_rate, self._on_tick)
        if scenario is not None:
            self.scenario = scenario
            self.live.replace_simulator(warmed_up(build_simulator(scenario)))
        self.get_logger().info("parameters set: " + ", ".join(p.name for p in params))

    # ---------------------------------------------------------------- input
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_twist(self, msg: TwistStamped) -> None:
        """Store one rod-tip velocity sample (no physics here)."""
        lin, stamp = msg.twist.linear, msg.header.stamp
        self.live.offer_twist(
            stamp.sec + stamp.nanosec * 1e-9, msg.header.frame_id, (lin.x, lin.y, lin.z),
            self._now(),
        )  # fmt: skip

    def _on_pose(self, msg: PoseStamped) -> None:
        """Store one rod-tip position, differentiated into a velocity sample."""
        p, stamp = msg.pose.position, msg.header.stamp
        self.live.offer_pose(
            stamp.sec + stamp.nanosec * 1e-9, msg.header.frame_id, (p.x, p.y, p.z), self._now()
        )

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.live.reset("~/reset service")
        response.success = True
        response.message = "line laid out again; waiting for rod-tip input"
        return response

    # ---------------------------------------------------------------- output
    def _on_tick(self) -> None:
        """Take the queued input, step within the budget (LiveCast.tick), publish."""
        s, start = self.settings, time.perf_counter()
        drain_queued(self.inputs, s.input_qos_depth, start + DRAIN_SHARE / s.publish_rate)
        out = self.live.tick(self._now(), time.perf_counter() + s.step_budget / s.publish_rate)
        if self.context.ok():  # shutting down (SIGINT): publishers are gone
            self._publish(out)

    def _publish(self, out: Output) -> None:
        s, snap, axes = self.settings, out.snapshot, self.live.axes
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
        self.live.published()

    def _on_diagnostics(self) -> None:
        now_wall, now = time.monotonic(), self._now()
        name = self.get_name()
        statuses = [
            messages.diagnostic_status(f"{name}: {what}", *status)
            for what, status in (
                ("simulation", self.live.simulation_status(now_wall)),
                ("input", self.live.input_status(now_wall, now)),
            )
        ]
        self.pub_diag.publish(
            messages.diagnostics_array(
                messages.header(self.live.stamp(now), self.settings.frame_id), statuses
            )
        )
        if statuses[0].message != self.last_status:
            self.get_logger().info(statuses[0].message)
            self.last_status = statuses[0].message
        self.live.new_window(now_wall)

    def destroy_node(self) -> None:
        """Flush and close the rerun recording (complete and readable after this), then
        destroy the node."""
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None
        super().destroy_node()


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
            node.get_logger().info(node.live.summary())
        else:  # after SIGINT/SIGTERM the context (and /rosout) is gone: console only
            print(f"[flycast_node] {node.live.summary()}", file=sys.stderr)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
