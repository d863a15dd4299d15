"""flycast_bag: write a rosbag2 of rod-tip twists from a scenario or a motion-capture CSV.

Usage::

    flycast_bag OUT --scenario msg_configs/benchmark.yaml [--set solver.ds=0.01]
    flycast_bag OUT --csv capture.csv [--columns position|velocity]
    options: --rate 500  --storage mcap|sqlite3  --topic /rod_tip/twist  --frame-id world
             --start-time 1767225600  --duration SECONDS  --force

The bag holds ``geometry_msgs/msg/TwistStamped`` on one topic, sampled at ``--rate`` Hz.
The cast plane is the frame's x-z plane (REP-103: linear.x forward, linear.z up, linear.y 0).
Header stamps and bag receive times are equal: ``start_time + t`` for sample time t, so a
replay with ``/clock`` is consistent with the stamps. The default start time is a fixed
epoch (2026-01-01T00:00:00Z) so that sample bags are reproducible; it is not zero because
the node reads a zero stamp as "unstamped".

CSV: comma-separated, one sample per row, optional header row. With a header, the columns
are found by name (``t,x,z`` positions in m, or ``t,vx,vz`` velocities in m/s; other columns
are ignored); without one, the first three columns are ``t`` and two values whose kind is
given by ``--columns``. Times in s, strictly increasing. Positions are differentiated by
first differences (velocity at the midpoints) and then, like velocities, resampled at the
rate by linear interpolation, between the first and last sample time.

Written with ``rosbags`` (the Jazzy type store; rosbag2 format version 9), which Jazzy's
``ros2 bag play`` reads. Errors (bad CSV, bad scenario, existing output) end with a one-line
message and exit status 1 (2 for bad usage).
"""

from __future__ import annotations

import argparse
import csv
import math
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from flycast_ros.live.tip_input import finite_difference_velocity

DEFAULT_START_TIME = 1767225600.0
"""s since the epoch: 2026-01-01T00:00:00Z, the first header stamp of a written bag."""

TWIST_TYPE = "geometry_msgs/msg/TwistStamped"


class BagError(RuntimeError):
    """A problem with the inputs or output of a bag tool, reported as one line."""


def read_csv_velocity(path: Path, columns: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """Read a motion-capture CSV; return sample times [n] (s) and velocities [n, 2] (m/s).

    ``columns`` is ``auto`` (from the header), ``position`` or ``velocity`` (for a CSV
    without header, or to override). Raises :class:`BagError` with the reason.
    """
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except OSError as exc:
        raise BagError(f"cannot read CSV {path}: {exc.strerror or exc}") from exc
    if not rows:
        raise BagError(f"CSV {path} is empty")
    names = [c.strip().lower() for c in rows[0]]
    try:
        float(names[0])
        has_header = False
    except ValueError:
        has_header = True
    if has_header:
        body = rows[1:]
        if {"t", "vx", "vz"} <= set(names) and columns in ("auto", "velocity"):
            idx, kind = [names.index(c) for c in ("t", "vx", "vz")], "velocity"
        elif {"t", "x", "z"} <= set(names) and columns in ("auto", "position"):
            idx, kind = [names.index(c) for c in ("t", "x", "z")], "position"
        else:
            raise BagError(
                f"CSV {path}: header {rows[0]} has neither t,x,z nor t,vx,vz"
                + ("" if columns == "auto" else f" for --columns {columns}")
            )
    else:
        if columns == "auto":
            raise BagError(f"CSV {path} has no header: say --columns position or velocity")
        body, idx, kind = rows, [0, 1, 2], columns
    try:
        data = np.array([[float(r[i]) for i in idx] for r in body], dtype=float)
    except (ValueError, IndexError) as exc:
        raise BagError(f"CSV {path}: a row is not numeric or too short ({exc})") from exc
    if data.shape[0] < 2:
        raise BagError(f"CSV {path}: need at least two samples, got {data.shape[0]}")
    if not np.all(np.isfinite(data)):
        raise BagError(f"CSV {path}: non-finite values")
    t = data[:, 0]
    if np.any(np.diff(t) <= 0.0):
        raise BagError(f"CSV {path}: times (column t) must be strictly increasing")
    if kind == "position":
        t_mid, vx, vz = finite_difference_velocity(t, data[:, 1], data[:, 2])
        return t_mid, np.column_stack((vx, vz))
    return t, data[:, 1:3].copy()


def resample(t: np.ndarray, v: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Samples (t [n], v [n, 2]) linearly interpolated at ``rate`` Hz from t[0] to t[-1]."""
    n = int(math.floor((t[-1] - t[0]) * rate + 1e-9)) + 1
    tq = t[0] + np.arange(n) / rate
    return tq, np.column_stack([np.interp(tq, t, v[:, k]) for k in range(2)])


def scenario_velocity(
    scenario_file: Path, overrides: dict[str, object], rate: float, duration: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's rod-tip velocity at ``rate`` Hz over its duration (or ``duration``)."""
    from flycast_ros.config.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(str(scenario_file), overrides=overrides)
    except ScenarioError as exc:
        raise BagError(f"scenario {scenario_file}: {exc}") from exc
    except OSError as exc:
        raise BagError(f"cannot read scenario {scenario_file}: {exc.strerror or exc}") from exc
    t_end = float(scenario.duration if duration is None else duration)
    n = int(math.floor(t_end * rate + 1e-9)) + 1
    t = np.arange(n) / rate
    v = np.array([np.asarray(scenario.rod_tip.velocity(float(ti)), dtype=float) for ti in t])
    return t, v.reshape(n, 2)


def write_twist_bag(
    out: Path,
    t: np.ndarray,
    v: np.ndarray,
    *,
    topic: str = "/rod_tip/twist",
    frame_id: str = "world",
    start_time: float = DEFAULT_START_TIME,
    storage: str = "mcap",
) -> int:
    """Write TwistStamped messages (linear.x = v[:, 0], linear.z = v[:, 1]) at stamps
    ``start_time + t`` to a new rosbag2 directory ``out``; returns the message count."""
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    twist_cls = typestore.types[TWIST_TYPE]
    header_cls = typestore.types["std_msgs/msg/Header"]
    time_cls = typestore.types["builtin_interfaces/msg/Time"]
    twist_body = typestore.types["geometry_msgs/msg/Twist"]
    vec_cls = typestore.types["geometry_msgs/msg/Vector3"]
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    try:
        with Writer(out, version=9, storage_plugin=plugin) as writer:
            conn = writer.add_connection(topic, TWIST_TYPE, typestore=typestore)
            start_ns = int(round(start_time * 1e9))
            for ti, (vx, vz) in zip(t, v, strict=True):
                ns = start_ns + int(round(float(ti) * 1e9))  # exact: no float epoch sums
                stamp = time_cls(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
                msg = twist_cls(
                    header=header_cls(stamp=stamp, frame_id=frame_id),
                    twist=twist_body(
                        linear=vec_cls(x=float(vx), y=0.0, z=float(vz)),
                        angular=vec_cls(x=0.0, y=0.0, z=0.0),
                    ),
                )
                writer.write(conn, ns, typestore.serialize_cdr(msg, TWIST_TYPE))
    except WriterError as exc:
        raise BagError(f"cannot write bag {out}: {exc}") from exc
    return len(t)


def _parse_set(items: Sequence[str]) -> dict[str, object]:
    import yaml

    overrides: dict[str, object] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise BagError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            overrides[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise BagError(f"--set {item!r}: the value is not valid YAML") from exc
    return overrides


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface of flycast_bag."""
    p = argparse.ArgumentParser(prog="flycast_bag", description=__doc__.split("\n")[0])
    p.add_argument("out", type=Path, help="bag directory to create")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--scenario", type=Path, help="scenario YAML: sample its rod-tip path")
    src.add_argument("--csv", type=Path, help="motion-capture CSV (t,x,z or t,vx,vz)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override (repeatable), e.g. --set rod_tip.peak_speed=25",
    )
    p.add_argument(
        "--columns",
        choices=("auto", "position", "velocity"),
        default="auto",
        help="CSV column kind when there is no header (default: from header)",
    )
    p.add_argument("--rate", type=float, default=500.0, help="samples per second (default 500)")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="seconds of a scenario to write (default: the scenario's duration)",
    )
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    p.add_argument("--topic", default="/rod_tip/twist")
    p.add_argument("--frame-id", default="world")
    p.add_argument(
        "--start-time",
        type=float,
        default=DEFAULT_START_TIME,
        help="header stamp of t = 0, s since the epoch (default 2026-01-01)",
    )
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 1 error, 2 usage)."""
    args = build_parser().parse_args(argv)
    try:
        if not (math.isfinite(args.rate) and 0.0 < args.rate <= 100_000.0):
            raise BagError(f"--rate must be in (0, 100000] Hz, got {args.rate}")
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise BagError(f"--duration must be positive, got {args.duration}")
        if not (math.isfinite(args.start_time) and args.start_time > 0.0):
            raise BagError(f"--start-time must be positive, got {args.start_time}")
        if args.csv is not None:
            t, v = resample(*read_csv_velocity(args.csv, args.columns), args.rate)
            t = t - t[0]
        else:
            t, v = scenario_velocity(args.scenario, _parse_set(args.set), args.rate, args.duration)
        if args.out.exists():
            if not args.force:
                raise BagError(f"{args.out} exists (use --force to replace it)")
            shutil.rmtree(args.out) if args.out.is_dir() else args.out.unlink()
        count = write_twist_bag(
            args.out,
            t,
            v,
            topic=args.topic,
            frame_id=args.frame_id,
            start_time=args.start_time,
            storage=args.storage,
        )
    except BagError as exc:
        print(f"flycast_bag: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("flycast_bag: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - a bug, but still one line and a status
        msg = " ".join(str(exc).split())
        print(f"flycast_bag: error: unexpected {type(exc).__name__}: {msg}", file=sys.stderr)
        return 1
    print(
        f"flycast_bag: wrote {count} messages on {args.topic} ({t[-1]:.3f} s at "
        f"{args.rate:g} Hz, {args.storage}) to {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
