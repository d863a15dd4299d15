"""flycast_node's parameters as a ROS user expects them: a ``/**`` params file applied under
any namespace and node name, descriptors with units, ranges and read-only, the scenario
overrides described from the scenario's schema without overriding what they do not set, and
``--help`` without starting ROS. In-process, each test in a ROS context of its own."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from test_ros_helpers import REPO, coarse_overrides, ros_context, spin_until

from flycast_ros.config.scenario import SCENARIO_KEYS
from flycast_ros.ros.node import FlycastNode
from flycast_ros.ros.params import NODE_PARAMETERS, PARAMETER_KEYS, READ_ONLY

NODE_YAML = REPO / "msg_configs" / "node.yaml"
NODE_YAML_POINTS = 201
"""Points of node.yaml's line: the benchmark's 5 m at ds 0.05 m, Hermite-Simpson, so 100
intervals, each with its midpoint, 2 x 100 + 1."""
BENCHMARK_POINTS = 501
"""Points of msg_configs/benchmark.yaml's own line: 5 m at ds 0.01 m, the box scheme."""
IN_THREAD = Parameter("solver_process", value=False)  # no worker process to start


@pytest.mark.parametrize(
    ("remaps", "name", "namespace"),
    [
        ([], "flycast_node", "/"),
        (["-r", "__ns:=/robot1"], "flycast_node", "/robot1"),
        (["-r", "__node:=caster"], "caster", "/"),
        (["-r", "__ns:=/robot1", "-r", "__node:=caster"], "caster", "/robot1"),
    ],
)
def test_node_yaml_applies_under_any_namespace_and_node_name(remaps, name, namespace):
    with ros_context() as (ctx, _):
        args = ["--ros-args", *remaps, "--params-file", str(NODE_YAML)]
        node = FlycastNode(context=ctx, parameter_overrides=[IN_THREAD], cli_args=args)
        try:
            assert (node.get_name(), node.get_namespace()) == (name, namespace)
            assert node.live.snapshot.s.size == NODE_YAML_POINTS != BENCHMARK_POINTS
            assert node.scenario.get("schedule.type") == "live"  # the file's, not benchmark's
        finally:
            node.destroy_node()


def test_descriptors_carry_units_ranges_and_read_only():
    """What ``ros2 param describe`` shows, through the node's describe_parameters service."""
    overrides = [Parameter(f"scenario.{k}", value=v) for k, v in coarse_overrides().items()]
    with ros_context() as (ctx, _):
        node = FlycastNode(context=ctx, parameter_overrides=[IN_THREAD, *overrides])
        rig = Node("rig", context=ctx)
        client = rig.create_client(DescribeParameters, "/flycast_node/describe_parameters")
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(rig)
        try:
            assert spin_until(ex, client.service_is_ready, 10.0)
            names = ["publish_rate", "buffer_size", "solver_timeout", "frame_id",
                     "scenario.solver.ds", "scenario.solver.time_scheme"]  # fmt: skip
            future = client.call_async(DescribeParameters.Request(names=names))
            assert spin_until(ex, future.done, 10.0)
            rate, buffer, timeout, frame, ds, scheme = future.result().descriptors
            assert rate.type == ParameterType.PARAMETER_DOUBLE and not rate.read_only
            assert "unit: Hz" in rate.description and rate.additional_constraints == "(0, 1000]"
            span = rate.floating_point_range[0]
            assert (span.from_value, span.to_value) == (0.0, 1000.0)
            assert buffer.type == ParameterType.PARAMETER_INTEGER and buffer.read_only
            span = buffer.integer_range[0]
            assert (span.from_value, span.to_value, span.step) == (2, 10_000_000, 1)
            assert timeout.read_only and "unit: s" in timeout.description
            assert frame.type == ParameterType.PARAMETER_STRING and not frame.floating_point_range
            assert "overrides solver.ds of the scenario file" in ds.description
            assert "unit: m" in ds.description and ds.dynamic_typing
            assert ds.floating_point_range[0].from_value == 0.0
            assert ds.additional_constraints == "> 0"
            assert scheme.additional_constraints == "one of newmark, bdf2, generalized_alpha"
            described = {n: node.describe_parameter(n) for n in PARAMETER_KEYS}
            assert all(d.description for d in described.values())
            assert {n for n, d in described.items() if d.read_only} == READ_ONLY
        finally:
            ex.shutdown(timeout_sec=1.0)
            node.destroy_node()
            rig.destroy_node()


def test_scenario_keys_not_set_keep_the_files_values():
    """benchmark.yaml (the default scenario file) sets keys away from the schema's defaults;
    the scenario.* parameters are all declared, but only the ones given override it."""
    with ros_context() as (ctx, _):
        node = FlycastNode(context=ctx, parameter_overrides=[
            IN_THREAD, Parameter("scenario.solver.ds", value=0.05)])  # fmt: skip
        try:
            unset = node.get_parameter("scenario.solver.time_scheme")
            assert unset.type_ == Parameter.Type.NOT_SET
            assert node.scenario.get("solver.time_scheme") == "newmark"  # not generalized_alpha
            assert node.scenario.get("schedule.type") == "adaptive"  # not fixed
            assert node.scenario.get("solver.ds") == 0.05  # the one given
            assert dict(node.settings.scenario_overrides) == {"solver.ds": 0.05}
            # one set at run time, as an integer for a float: applied, the rest still the file's
            (ok,) = node.set_parameters([Parameter("scenario.solver.gamma", value=1)])
            assert ok.successful, ok.reason
            assert node.get_parameter("scenario.solver.gamma").type_ == Parameter.Type.DOUBLE
            assert node.scenario.get("solver.gamma") == 1.0
            assert node.scenario.get("solver.time_scheme") == "newmark"
            (refused,) = node.set_parameters([Parameter("scenario.solver.gamma", value=2)])
            assert not refused.successful and "scenario.solver.gamma" in refused.reason
            # null at run time (ros2 param set ... null, or a loaded dump): the file's again
            (ok,) = node.set_parameters([Parameter("scenario.solver.ds", value="null")])
            assert ok.successful, ok.reason
            assert node.scenario.get("solver.ds") == 0.01  # benchmark.yaml's, not 0.05
            assert "solver.ds" not in node.settings.scenario_overrides
            assert node.live.snapshot.s.size == BENCHMARK_POINTS  # the line laid out again
        finally:
            node.destroy_node()


def _dumped(value: ParameterValue) -> object:
    """A parameter value as ``ros2 param dump`` writes it (ros2param.api.get_value): None for
    an unset one, which yaml.dump writes as null."""
    return {
        ParameterType.PARAMETER_NOT_SET: None,
        ParameterType.PARAMETER_BOOL: value.bool_value,
        ParameterType.PARAMETER_INTEGER: value.integer_value,
        ParameterType.PARAMETER_DOUBLE: value.double_value,
        ParameterType.PARAMETER_STRING: value.string_value,
    }[value.type]


def test_a_dump_of_the_node_loads_back_as_its_params_file(tmp_path: Path):
    """``ros2 param dump`` then ``--params-file`` of the dump: the same settings and scenario.
    The dump lists every declared parameter, the scenario overrides never set as null."""
    dump = tmp_path / "flycast_node.yaml"
    with ros_context() as (ctx, _):
        args = ["--ros-args", "--params-file", str(NODE_YAML)]
        node = FlycastNode(context=ctx, parameter_overrides=[IN_THREAD], cli_args=args)
        try:
            names = node.list_parameters([], 0).names
            tree: dict = {}
            for param in node.get_parameters(names):
                *parents, leaf = param.name.split(".")
                branch = tree
                for part in parents:
                    branch = branch.setdefault(part, {})
                branch[leaf] = _dumped(param.get_parameter_value())
            dump.write_text(yaml.dump({"flycast_node": {"ros__parameters": tree}}))
            settings, overrides = node.settings, dict(node.settings.scenario_overrides)
            scenario = {key.name: node.scenario.get(key.name) for key in SCENARIO_KEYS}
        finally:
            node.destroy_node()
    assert "ds: null" not in dump.read_text() and "gamma: null" in dump.read_text()
    with ros_context() as (ctx, _):
        args = ["--ros-args", "--params-file", str(dump)]
        node = FlycastNode(context=ctx, parameter_overrides=[IN_THREAD], cli_args=args)
        try:
            assert node.settings == settings
            assert dict(node.settings.scenario_overrides) == overrides
            assert overrides["solver.ds"] == 0.05 and "solver.gamma" not in overrides
            assert {key.name: node.scenario.get(key.name) for key in SCENARIO_KEYS} == scenario
            unset = node.get_parameter("scenario.solver.gamma")
            assert unset.type_ == Parameter.Type.NOT_SET  # null: the file's value, unset
        finally:
            node.destroy_node()


def test_help_prints_usage_and_every_parameter_without_starting_ros(tmp_path: Path):
    logs = tmp_path / "ros_logs"  # rclpy.init opens its log file here
    proc = subprocess.run(
        [str(Path(sys.executable).parent / "flycast_node"), "--help"],
        env={**os.environ, "ROS_LOG_DIR": str(logs)}, capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: flycast_node")
    for key in (*NODE_PARAMETERS, *SCENARIO_KEYS):  # a paragraph each: name (type; ...)
        assert re.search(rf"^{re.escape(key.name)}  \({re.escape(key.type_name)}[;)]",
                         proc.stdout, re.M), key.name  # fmt: skip
    assert re.search(r"^publish_rate  \(float; default 60\.0; unit Hz; range \(0, 1000\]\)\n"
                     r"    output rate", proc.stdout, re.M)  # fmt: skip
    assert max(len(line) for line in proc.stdout.splitlines()) <= 100
    assert not logs.exists()
