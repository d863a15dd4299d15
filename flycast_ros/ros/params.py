"""Parameters of flycast_node: the validated :class:`Settings` and the scenario they name.

No node code here. :class:`Settings` declares every parameter once (type, default, unit,
range, description, read-only: :data:`NODE_PARAMETERS`); the node declares them with ROS
descriptors made from it and hands their values to :func:`validate_settings`, at start-up (an
invalid value stops the node with a message naming the parameter) and for every run-time
change (refused with the reason; the previous settings stay). Any ``scenario.<key>``
parameter overrides that key of the scenario file, e.g. ``scenario.solver.ds``, described
from the scenario's schema (:data:`~flycast_ros.config.scenario.SCENARIO_KEYS`); a key not
set, or set to null (:data:`UNSET`), keeps the file's value (so an override cannot make a key
null), and a changed scenario rebuilds the line. Units SI.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from flycast_ros.config.scenario import (
    SCENARIO_KEYS,
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_keys_table,
)
from flycast_ros.config.schema import TEXT_WIDTH, Key, core_default, table
from flycast_ros.live.tip_input import DEFAULT_CAPACITY, DEFAULT_MAX_SPEED, AxisMap, RodTipInput
from flycast_ros.viz.colours import TENSION_FULL_SCALE

if TYPE_CHECKING:
    from flycast_ros.viz.rerun_log import CastLogger
    from flycast_ros.viz.sinks import SinkSpec

SCENARIO_PREFIX = "scenario."

BUILTIN = {"use_sim_time", "start_type_description_service"}
"""Parameters every rclpy node has."""


class ParameterError(ValueError):
    """An invalid parameter; ``name`` is the parameter, the message says why."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(f"parameter '{name}': {reason}")
        self.name = name
        self.reason = reason


def _parameter(default: Any, description: str, unit: str = "", bounds: str | None = None, *,
               read_only: bool = False, non_empty: bool = False) -> Any:  # fmt: skip
    """A field of :class:`Settings` that is a node parameter (a :class:`Key` of the type of
    its default; ``read_only``: fixed at start-up, it shapes publishers, buffers, processes)."""
    spec = {"description": description, "unit": unit, "bounds": bounds, "read_only": read_only,
            "non_empty": non_empty}  # fmt: skip
    return field(default=default, metadata={"parameter": spec})


_TOPIC = {"read_only": True, "non_empty": True}


@dataclass(frozen=True)
class Settings:
    """Validated node parameters, each field declared once as a parameter (its default, what
    it means, unit, range; :data:`NODE_PARAMETERS`), and the scenario overrides."""

    scenario_file: str = _parameter(
        "", "scenario YAML (line, fly, air, solver, schedule; not its rod-tip motion: the rod "
        "tip is the input); empty: the package's benchmark; relative: the current folder, "
        "else the package's")
    scenario_overrides: Mapping[str, Any] = field(default_factory=dict)
    """The ``scenario.<key>`` parameters set: dotted scenario key -> value."""
    twist_topic: str = _parameter(
        "rod_tip/twist", "rod-tip velocity input, geometry_msgs/TwistStamped", **_TOPIC)
    pose_topic: str = _parameter(
        "rod_tip/pose", "rod-tip pose input, geometry_msgs/PoseStamped (when pose_enabled)",
        read_only=True)
    pose_enabled: bool = _parameter(
        False, "also subscribe to pose_topic and differentiate it", read_only=True)
    marker_topic: str = _parameter(
        "line/marker", "visualization_msgs/Marker output: the line coloured by tension", **_TOPIC)
    state_topic: str = _parameter(
        "line/state", "sensor_msgs/PointCloud2 output: x, y, z, s, tension, shear, curvature",
        **_TOPIC)
    force_topic: str = _parameter(
        "line/rod_tip_force", "geometry_msgs/WrenchStamped output: the line's pull on the rod "
        "tip", **_TOPIC)
    frame_id: str = _parameter(
        "cast", "frame of the published line (origin at the rod tip's start, the input frame's "
        "axes)", non_empty=True)
    input_frame_id: str = _parameter(
        "", "if non-empty, input in any other frame is dropped")
    axis_forward: str = _parameter(
        core_default(AxisMap, "forward"),
        "input-frame axis of the cast's forward direction (+x, -y, ...)")
    axis_up: str = _parameter(
        core_default(AxisMap, "up"), "input-frame axis pointing up in the cast plane (+z, ...)")
    publish_rate: float = _parameter(
        60.0, "output rate, also the stepping tick", "Hz", "(0, 1000]")
    step_budget: float = _parameter(
        0.6, "share of a tick's period spent stepping at most", bounds="(0, 0.95]")
    max_lag: float = _parameter(
        0.2, "when the simulation lags the input by more, input time is skipped", "s",
        "(0, 60]")
    max_speed: float = _parameter(
        DEFAULT_MAX_SPEED, "faster input samples are dropped", "m/s", "(0, 1e4]")
    input_timeout: float = _parameter(
        0.05, "without input for this long the line goes on with the clock, the rod tip held "
        "still", "s", "(0, 3600]")
    jump_back_threshold: float = _parameter(
        core_default(RodTipInput, "jump_back_threshold"),
        "a stamp jumping back by more resets the line", "s", "(0, 1e6]")
    out_of_plane_ratio: float = _parameter(
        0.5, "out-of-plane speed / in-plane speed above which input is flagged",
        bounds="[0, 1e6]")
    buffer_size: int = _parameter(
        DEFAULT_CAPACITY, "rod-tip samples kept at most", bounds="[2, 1e7]", read_only=True)
    input_qos_depth: int = _parameter(
        1000, "depth of the input subscriptions (a burst this long survives)",
        bounds="[1, 1e5]", read_only=True)
    marker_width: float = _parameter(0.01, "drawn line width of the marker", "m", "(0, 10]")
    tension_full_scale: float = _parameter(
        TENSION_FULL_SCALE, "tension drawn red in the marker (green at 0, blue: compression)",
        "N", "(0, 1e6]")
    diagnostics_period: float = _parameter(
        1.0, "between /diagnostics messages", "s", "(0, 3600]", read_only=True)
    loop_topic: str = _parameter(
        "line/loop", "std_msgs/Float64MultiArray output: loop metrics (messages.LOOP_FIELDS)",
        **_TOPIC)
    rerun_sink: str = _parameter(
        "none", "rerun recording: none, rrd[:PATH], spawn, connect[:URL], auto (joined by ,)",
        read_only=True)
    rerun_rate: float = _parameter(
        30.0, "line frames logged to rerun at most, per simulated second", "Hz", "(0, 1000]")
    solver_process: bool = _parameter(
        True, "step the line in a worker process on a core of its own (false: in the node's "
        "thread, for a single-core machine)", read_only=True)
    solver_timeout: float = _parameter(
        2.0, "without a heartbeat from the solver's process for this long it counts as hung "
        "and is restarted (the line laid out again)", "s", "(0, 3600]", read_only=True)


NODE_PARAMETERS: tuple[Key, ...] = tuple(
    Key(f.name, type(f.default), f.default, **f.metadata["parameter"])
    for f in fields(Settings) if "parameter" in f.metadata
)  # fmt: skip
"""The node's own parameters, in the order of :class:`Settings`."""

PARAMETER_KEYS: dict[str, Key] = {
    **{key.name: key for key in NODE_PARAMETERS},
    **{SCENARIO_PREFIX + key.name: key for key in SCENARIO_KEYS},
}
"""Every declared parameter's key by parameter name, ``scenario.<key>`` included."""

READ_ONLY = {key.name for key in NODE_PARAMETERS if key.read_only}
"""Parameters fixed at start-up (they shape publishers, subscriptions, buffers, processes)."""

NODE_COLUMNS = ("name", "type", "default", "unit", "range", "read-only", "description")


def node_parameters_table(markdown: bool = True) -> str:
    """The node's parameters as a table: markdown (docs/node.md's) or plain text (``--help``)."""
    return table(NODE_PARAMETERS, NODE_COLUMNS, markdown)


def help_text() -> str:
    """``flycast_node --help``: usage, the parameters, the scenario overrides."""
    prose = (
        "usage: flycast_node [-h] [--ros-args [--params-file FILE] [-p NAME:=VALUE ...] "
        "[-r __ns:=/NAMESPACE] [-r __node:=NAME]]",
        "The live fly-line simulation: rod-tip velocity in (twist_topic, TwistStamped), the "
        "simulated line out (marker_topic, state_topic, force_topic, loop_topic, /diagnostics) "
        "in real time. Parameters are ROS 2 parameters: -p NAME:=VALUE, or a params file "
        "keyed /**: (msg_configs/node.yaml). Units SI; read-only ones are fixed at start-up.",
        "Scenario overrides: -p scenario.KEY:=VALUE overrides KEY of the scenario file (e.g. "
        "-p scenario.solver.ds:=0.02); a key not set, or null, keeps the file's value (an "
        "override cannot make a key null). Changing one at run time lays the line out again. "
        "The keys (default: when neither file nor override gives one):",
    )
    usage, about, overrides = (textwrap.fill(p, TEXT_WIDTH, subsequent_indent=indent,
                                             break_on_hyphens=False)
                               for p, indent in zip(prose, ("    ", "", ""), strict=True))
    return "\n\n".join((usage, about, node_parameters_table(markdown=False), overrides,
                        scenario_keys_table(markdown=False)))  # fmt: skip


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


def check_rerun_sink(text: str) -> SinkSpec:
    """The sink of a ``rerun_sink`` value (:func:`flycast_ros.viz.sinks.parse_sink`, which
    imports no rerun); :class:`ParameterError` when it cannot be read."""
    from flycast_ros.viz.sinks import parse_sink

    try:
        return parse_sink(text)
    except ValueError as exc:
        raise ParameterError("rerun_sink", str(exc)) from exc


UNSET = "null"
"""A ``scenario.<key>`` given as this leaves the scenario file's value: what ``ros2 param
dump`` writes for an override never set (YAML null, which rcl reads as this string)."""


def override_unset(value: Any) -> bool:
    """Whether a ``scenario.<key>`` parameter's value sets nothing: unset (None) or UNSET."""
    return value is None or value == UNSET


def validate_settings(values: Mapping[str, Any]) -> Settings:
    """Settings from parameter values (name -> python value); raises :class:`ParameterError`.

    ``values`` holds the node's parameters (one left out takes its default) plus any
    ``scenario.<key>`` overrides (None or UNSET: not set), each checked on its own here (the
    scenario as a whole is checked when it is loaded); unknown names are refused (a typo must
    not be silently ignored).
    """
    overrides = {}
    for name, value in values.items():
        if name.startswith(SCENARIO_PREFIX):
            if override_unset(value):
                continue
            key = PARAMETER_KEYS.get(name)
            problem = None if key is None else key.problem(value)
            if problem is not None:
                raise ParameterError(name, problem)
            overrides[name[len(SCENARIO_PREFIX) :]] = (
                list(value) if isinstance(value, Sequence) and not isinstance(value, str)
                else value
            )  # fmt: skip
        elif name not in PARAMETER_KEYS and name not in BUILTIN and not name.startswith(
            "qos_overrides."
        ):
            raise ParameterError(name, "unknown parameter (scenario keys go under 'scenario.')")
    checked = {}
    for key in NODE_PARAMETERS:
        value = values.get(key.name, key.default)
        problem = key.problem(value)
        if problem is not None:
            raise ParameterError(key.name, problem)
        checked[key.name] = key.typed(value)
    if checked["pose_enabled"] and not checked["pose_topic"].strip():
        raise ParameterError("pose_topic", "must not be empty when pose_enabled is true")
    try:
        AxisMap(checked["axis_forward"], checked["axis_up"])
    except ValueError as exc:
        name = "axis_up" if "up" in str(exc).split(" axis")[0] else "axis_forward"
        raise ParameterError(name, str(exc)) from exc
    check_rerun_sink(checked["rerun_sink"])
    return Settings(scenario_overrides=overrides, **checked)


def validate_change(
    values: Mapping[str, Any], changed: Mapping[str, Any], current: Settings
) -> tuple[Settings, Scenario | None]:
    """A run-time change: the settings of ``values`` (every current parameter value) updated
    by ``changed``, and the new scenario when the change touches it (else None). Raises
    :class:`ParameterError` for a read-only or invalid parameter."""
    for name in changed:
        if name in READ_ONLY:
            raise ParameterError(name, "read-only")
    settings = validate_settings({**values, **changed})
    key = (settings.scenario_file, dict(settings.scenario_overrides))
    if key == (current.scenario_file, dict(current.scenario_overrides)):
        return settings, None
    return settings, load_node_scenario(settings)


def open_recorder(settings: Settings, title: str) -> CastLogger | None:
    """The rerun logger of ``settings.rerun_sink`` (None when it records nothing); a sink that
    cannot be opened (no viewer to connect to, an unwritable file) is a parameter error."""
    spec = check_rerun_sink(settings.rerun_sink)
    if spec.empty:
        return None
    from flycast_ros.viz.rerun_log import CastLogger

    try:
        return CastLogger.from_sink(
            spec,
            rate=settings.rerun_rate,
            tension_full_scale=settings.tension_full_scale,
            title=title,
        )
    except Exception as exc:  # noqa: BLE001 - rerun's errors vary by sink
        raise ParameterError("rerun_sink", f"cannot open {settings.rerun_sink!r}: {exc}") from exc
