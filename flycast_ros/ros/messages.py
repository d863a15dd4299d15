"""ROS messages built from a line snapshot: pure functions, no rclpy node.

Everything here takes a snapshot of the core (:class:`flycast_ros.core.simulation.LineSnapshot`
or anything with the same fields) plus a ``std_msgs/Header`` and returns a message, so that
the node stays thin and the message layout can be tested without DDS.

Frames: the core's line lives in the cast plane, REP-103 (x forward, z up), origin at the
rod tip's start. An :class:`~flycast_ros.ros.tip_input.AxisMap` places that plane in the
published frame (by default cast-plane x -> frame x, cast-plane z -> frame z, y = 0).

Tension colour scale of ``line/marker`` (fixed, so colours mean the same in every frame):

* compression (tension < 0): blue ``(0.2, 0.4, 1.0)``;
* tension 0 .. ``full_scale`` N: green ``(0, 1, 0)`` -> yellow ``(1, 1, 0)`` at half scale ->
  red ``(1, 0, 0)`` at full scale, linear in between, clamped to red above full scale.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Protocol

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, WrenchStamped
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker

from flycast_ros.ros.tip_input import AxisMap

COMPRESSION_RGB = (0.2, 0.4, 1.0)
"""Colour of points under compression (tension < 0)."""

DEFAULT_TENSION_FULL_SCALE = 2.0
"""N; tension drawn red. A 5-weight line's tension peaks near 1-2 N at the rod tip."""

STATE_FIELDS = ("x", "y", "z", "s", "tension", "shear", "curvature")
"""Fields of ``line/state``, all float32, in this order: position (m) in the published frame,
arc length from the rod tip (m), tension (N, > 0 pulling), shear (N), curvature (1/m)."""


class Snapshot(Protocol):
    """The fields of the core's LineSnapshot these functions read."""

    t: float
    s: np.ndarray
    x: np.ndarray
    z: np.ndarray
    tension: np.ndarray
    shear: np.ndarray
    curvature: np.ndarray
    rod_tip_force: np.ndarray


def snapshot_is_finite(snap: Snapshot) -> bool:
    """True when every published quantity of ``snap`` is finite (never publish garbage)."""
    arrays = (snap.s, snap.x, snap.z, snap.tension, snap.shear, snap.curvature, snap.rod_tip_force)
    return all(bool(np.all(np.isfinite(np.asarray(a, dtype=float)))) for a in arrays)


def tension_colours(
    tension: np.ndarray, full_scale: float = DEFAULT_TENSION_FULL_SCALE
) -> np.ndarray:
    """RGB colours [n, 3] in 0..1 for tensions [n] (N) on the module's fixed scale."""
    if not full_scale > 0.0:
        raise ValueError(f"full_scale must be positive, got {full_scale}")
    tension = np.asarray(tension, dtype=float)
    u = np.clip(tension / full_scale, 0.0, 1.0)
    rgb = np.empty((tension.size, 3))
    rgb[:, 0] = np.clip(2.0 * u, 0.0, 1.0)
    rgb[:, 1] = np.clip(2.0 * (1.0 - u), 0.0, 1.0)
    rgb[:, 2] = 0.0
    rgb[tension < 0.0] = COMPRESSION_RGB
    return rgb


def line_marker(
    snap: Snapshot,
    header: Header,
    axes: AxisMap | None = None,
    *,
    width: float = 0.01,
    full_scale: float = DEFAULT_TENSION_FULL_SCALE,
    ns: str = "flycast_line",
    marker_id: int = 0,
) -> Marker:
    """``visualization_msgs/Marker`` LINE_STRIP through the nodes, coloured by tension.

    ``width`` is the drawn line width (m). One point and one colour per node.
    """
    axes = axes or AxisMap()
    pts = axes.to_frame(snap.x, snap.z)
    rgb = tension_colours(snap.tension, full_scale)
    m = Marker()
    m.header = header
    m.ns = ns
    m.id = marker_id
    m.type = Marker.LINE_STRIP
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = float(width)
    m.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    m.frame_locked = False
    m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in pts]
    m.colors = [ColorRGBA(r=float(c[0]), g=float(c[1]), b=float(c[2]), a=1.0) for c in rgb]
    return m


def state_dtype() -> np.dtype:
    """numpy structured dtype of one ``line/state`` point: little-endian float32 fields."""
    return np.dtype([(name, "<f4") for name in STATE_FIELDS])


def pointfields_from_dtype(dtype: np.dtype) -> list[PointField]:
    """PointField list (name, offset from the dtype, FLOAT32, count 1) for a float32 dtype."""
    fields = []
    for name in dtype.names:
        sub, offset = dtype.fields[name][:2]
        if sub != np.dtype("<f4"):
            raise ValueError(f"field {name!r} is {sub}, only little-endian float32 is supported")
        fields.append(PointField(name=name, offset=offset, datatype=PointField.FLOAT32, count=1))
    return fields


def line_state_cloud(snap: Snapshot, header: Header, axes: AxisMap | None = None) -> PointCloud2:
    """``sensor_msgs/PointCloud2``, one point per node, float32 fields :data:`STATE_FIELDS`."""
    axes = axes or AxisMap()
    pts = axes.to_frame(snap.x, snap.z)
    dtype = state_dtype()
    arr = np.empty(pts.shape[0], dtype=dtype)
    arr["x"], arr["y"], arr["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    arr["s"] = snap.s
    arr["tension"] = snap.tension
    arr["shear"] = snap.shear
    arr["curvature"] = snap.curvature
    msg = PointCloud2()
    msg.header = header
    msg.height = 1
    msg.width = int(arr.size)
    msg.fields = pointfields_from_dtype(dtype)
    msg.is_bigendian = False
    msg.point_step = dtype.itemsize
    msg.row_step = dtype.itemsize * int(arr.size)
    msg.data = arr.tobytes()
    msg.is_dense = bool(np.all(np.isfinite(pts)))
    return msg


def cloud_to_array(msg: PointCloud2) -> np.ndarray:
    """Inverse of :func:`line_state_cloud` for float32 clouds: a structured array [width]."""
    dtype = np.dtype(
        {
            "names": [f.name for f in msg.fields],
            "formats": [(">f4" if msg.is_bigendian else "<f4") for _ in msg.fields],
            "offsets": [f.offset for f in msg.fields],
            "itemsize": msg.point_step,
        }
    )
    return np.frombuffer(bytes(msg.data), dtype=dtype, count=msg.width * msg.height)


def rod_tip_wrench(snap: Snapshot, header: Header, axes: AxisMap | None = None) -> WrenchStamped:
    """``geometry_msgs/WrenchStamped``: the line's pull on the rod tip (N), no torque."""
    axes = axes or AxisMap()
    f = axes.to_frame([snap.rod_tip_force[0]], [snap.rod_tip_force[1]])[0]
    msg = WrenchStamped()
    msg.header = header
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in f)
    return msg


def _format(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def diagnostic_status(
    name: str,
    level: bytes,
    message: str,
    values: Mapping[str, object],
    hardware_id: str = "flycast_ros",
) -> DiagnosticStatus:
    """One ``DiagnosticStatus``; ``level`` is ``DiagnosticStatus.OK/WARN/ERROR/STALE``.

    Floats are written with 6 significant digits, booleans as true/false.
    """
    status = DiagnosticStatus()
    status.level = level
    status.name = name
    status.message = message
    status.hardware_id = hardware_id
    status.values = [KeyValue(key=str(k), value=_format(v)) for k, v in values.items()]
    return status


def diagnostics_array(header: Header, statuses: Iterable[DiagnosticStatus]) -> DiagnosticArray:
    """``diagnostic_msgs/DiagnosticArray`` for ``/diagnostics``."""
    msg = DiagnosticArray()
    msg.header = header
    msg.status = list(statuses)
    return msg
