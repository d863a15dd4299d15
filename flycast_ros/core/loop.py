"""Loop metrics of a line shape (REP-103: x forward, z up).

Definitions (used by the node, the rerun log and the validation):

- The line has a *loop* when it folds over: its foremost node (largest x) lies strictly
  inside the line, more than ``margin`` ahead of both the rod tip and the fly.
- *Loop front*: that foremost node (x, z) and its arc length s.
- *Nose*: the nodes within ``depth`` (m) behind the front, x >= x_front - depth.
- *Loop height*: the nose's vertical extent, max z - min z (m): the distance between the
  upper and lower legs where they turn around.
- *Leading-edge slope*: (z_top - z_bottom) / (x_top - x_bottom) between the nose's highest
  and lowest nodes; positive when the top leads.
- *Curvature position*: +1 when the nose's largest |curvature| lies above the nose's middle
  height, -1 below.
- *Forward speed*: d(x_front)/dt over recorded frames (m/s).
- *Turnover time*: the first time, after a loop has existed, that the fly is the foremost
  node again (the fly leg has unrolled).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LoopState:
    """Loop metrics of one line shape; NaN where there is no loop."""

    exists: bool
    front_x: float
    front_z: float
    front_s: float
    height: float
    leading_edge_slope: float
    curvature_position: float


NO_LOOP = LoopState(False, *([float("nan")] * 6))


def loop_state(
    s: np.ndarray,
    x: np.ndarray,
    z: np.ndarray,
    curvature: np.ndarray,
    depth: float = 0.3,
    margin: float = 0.02,
) -> LoopState:
    """Loop metrics of the line s, x, z, curvature [nn] (m, m, m, 1/m)."""
    k = int(np.argmax(x))
    if k in (0, x.size - 1) or x[k] - x[0] < margin or x[k] - x[-1] < margin:
        return NO_LOOP
    nose = x >= x[k] - depth
    zn, xn = z[nose], x[nose]
    top, bottom = int(np.argmax(zn)), int(np.argmin(zn))
    dx = xn[top] - xn[bottom]
    slope = (zn[top] - zn[bottom]) / dx if dx != 0 else float("inf") * np.sign(zn[top] - zn[bottom])
    bend = int(np.argmax(np.abs(curvature[nose])))
    middle = 0.5 * (zn[top] + zn[bottom])
    return LoopState(
        True,
        float(x[k]),
        float(z[k]),
        float(s[k]),
        float(zn[top] - zn[bottom]),
        float(slope),
        1.0 if zn[bend] > middle else -1.0,
    )


@dataclass(frozen=True)
class LoopHistory:
    """Loop metrics over recorded frames t [nt]: each field [nt], plus the turnover time."""

    t: np.ndarray
    exists: np.ndarray
    front_x: np.ndarray
    front_z: np.ndarray
    height: np.ndarray
    leading_edge_slope: np.ndarray
    curvature_position: np.ndarray
    forward_speed: np.ndarray
    turnover_time: float  # s; NaN if the loop never turned over


class LoopTracker:
    """Loop metrics frame by frame, as :func:`flycast_ros.core.loop.loop_history` defines them
    over a whole cast: the state (:func:`~flycast_ros.core.loop.loop_state`), the forward speed
    between consecutive updates where both have a loop, and the turnover (the first update,
    after a loop has existed, where the fly is the foremost node)."""

    def __init__(self, **loop_kw: float) -> None:
        self.loop_kw = loop_kw
        self.reset()

    def reset(self) -> None:
        """Forget the previous frames (a new cast)."""
        self.state: LoopState = NO_LOOP
        self.t: float | None = None
        self.forward_speed = float("nan")
        self.seen_loop = False
        self.turnover_time = float("nan")

    def update(self, t: float, s, x, z, curvature) -> tuple[LoopState, float, bool]:
        """Metrics at time t (s) of the line s, x, z, curvature [nn]: (state, forward speed
        (m/s, NaN unless this and the previous update have a loop), turned over just now)."""
        state = loop_state(s, x, z, curvature, **self.loop_kw)
        speed = float("nan")
        if state.exists and self.state.exists and self.t is not None and t > self.t:
            speed = (state.front_x - self.state.front_x) / (t - self.t)
        turned = False
        if self.seen_loop and np.isnan(self.turnover_time) and int(np.argmax(x)) == len(x) - 1:
            self.turnover_time, turned = float(t), True
        self.seen_loop |= state.exists
        self.state, self.t, self.forward_speed = state, float(t), speed
        return state, speed, turned


def loop_history(
    t: np.ndarray, s: np.ndarray, x: np.ndarray, z: np.ndarray, curvature: np.ndarray, **kw
) -> LoopHistory:
    """Loop metrics of frames t [nt] with x, z, curvature [nt, nn]; ``kw`` as :func:`loop_state`."""
    tracker = LoopTracker(**kw)
    states, speed = [], np.full(t.size, np.nan)
    for i in range(t.size):
        state, speed[i], _ = tracker.update(float(t[i]), s, x[i], z[i], curvature[i])
        states.append(state)
    return LoopHistory(
        t=t,
        exists=np.array([st.exists for st in states]),
        front_x=np.array([st.front_x for st in states]),
        front_z=np.array([st.front_z for st in states]),
        height=np.array([st.height for st in states]),
        leading_edge_slope=np.array([st.leading_edge_slope for st in states]),
        curvature_position=np.array([st.curvature_position for st in states]),
        forward_speed=speed,
        turnover_time=tracker.turnover_time,
    )
