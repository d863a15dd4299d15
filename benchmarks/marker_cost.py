"""What a ``line/marker`` costs the live node to build and serialise, by node count.

    .venv/bin/python benchmarks/marker_cost.py [--nodes 101 201 501] [--calls 200]

Why
---
A profile of flycast_node at the converged settings (py-spy on the node during
``node_e2e.py``; the node's thread only) found about as many samples in building and
publishing ``line/marker`` (a LINE_STRIP with a point and a colour per node, at the
publish rate) as in stepping the line. This measures that cost two ways:

- as message objects: ``visualization_msgs/Marker`` with a ``geometry_msgs/Point`` and a
  ``std_msgs/ColorRGBA`` per node, serialised by rclpy (what ``Publisher.publish`` does
  with a message: the node's way before the bytes), built here;
- as bytes: :func:`flycast_ros.ros.messages.line_marker`, the serialised message that
  ``Publisher.publish`` hands on as it is.

Both from the same snapshot (a laid-out line with a tension ramp); the bytes read back as
the same message (asserted here; ``test/test_ros_messages.py`` checks it field by field).
Best of 5 batches of ``--calls`` calls, one core. Prints the table and writes
benchmarks/results/marker_cost.md.
"""

from __future__ import annotations

import argparse
from types import SimpleNamespace

import _common
import numpy as np
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from flycast_ros.ros import messages
from flycast_ros.viz.colours import TENSION_FULL_SCALE, tension_colours

PUBLISH_RATE = 60.0  # Hz: node.yaml's publish_rate


def as_objects(snap: SimpleNamespace, header) -> bytes:
    """The marker as message objects, serialised by rclpy."""
    m = Marker(header=header, ns="flycast_line", type=Marker.LINE_STRIP, action=Marker.ADD)
    m.pose.orientation.w = 1.0
    m.scale.x = 0.01
    m.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    m.points = [Point(x=float(x), y=0.0, z=float(z)) for x, z in zip(snap.x, snap.z, strict=True)]
    rgb = tension_colours(snap.tension, TENSION_FULL_SCALE)
    m.colors = [ColorRGBA(r=float(c[0]), g=float(c[1]), b=float(c[2]), a=1.0) for c in rgb]
    return serialize_message(m)


def best_us(call, calls: int) -> float:
    """Least mean time (us) of ``call()`` over 5 batches of ``calls``."""
    return 1e6 * min(_common.mean_per_call(call, calls) for _ in range(5))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, nargs="+", default=[101, 201, 501])
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--out", default="marker_cost.md")
    args = parser.parse_args()
    header = messages.header(1.0, "cast")
    lines = [
        f"{_common.machine()}. Best of 5 batches of {args.calls} calls; the share of one core "
        f"at {PUBLISH_RATE:g} markers a second.",
        "",
        "| nodes | as message objects (us) | as bytes (us) | ratio | one core at "
        f"{PUBLISH_RATE:g} Hz, objects (%) | one core at {PUBLISH_RATE:g} Hz, bytes (%) |",
        "|---|---|---|---|---|---|",
    ]
    for n in args.nodes:
        s = np.linspace(0.0, 5.0, n)
        snap = SimpleNamespace(x=-s, z=0.1 * np.sin(s), tension=np.linspace(-0.2, 2.5, n))
        slow = as_objects(snap, header)
        fast = messages.line_marker(snap, header)
        assert deserialize_message(fast, Marker) == deserialize_message(slow, Marker)
        t_slow = best_us(lambda snap=snap: as_objects(snap, header), args.calls)
        t_fast = best_us(lambda snap=snap: messages.line_marker(snap, header), args.calls)
        lines.append(
            f"| {n} | {t_slow:.0f} | {t_fast:.0f} | {t_slow / t_fast:.1f} | "
            f"{1e-4 * t_slow * PUBLISH_RATE:.1f} | {1e-4 * t_fast * PUBLISH_RATE:.1f} |"
        )
        print(lines[-1], flush=True)
    table = "\n".join(lines) + "\n"
    print(table)
    _common.write(args.out, "What a line/marker costs the live node", table)


if __name__ == "__main__":
    main()
