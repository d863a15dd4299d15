"""A whole cast run offline: the line recorded at fixed output times, and every step's health."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flycast_ros.core.model import F1
from flycast_ros.core.rod_tip import RodTipMotion
from flycast_ros.core.simulation import Simulator


@dataclass(frozen=True)
class CastResult:
    """The recorded cast, REP-103, SI units (see LineSnapshot for signs).

    Frames (nt of them, every output interval, t = 0 included): t [nt]; x, z, tension,
    shear, curvature [nt, nn]; tip_velocity, fly_velocity, rod_tip_force [nt, 2]; dt and
    iterations [nt] of the step that ended at each frame (0 at t = 0).
    Steps (ns of them): step_t, step_dt, step_iterations, step_retries, step_factorizations
    [ns] (Jacobians factorised in the accepted solve);
    step_tip_tension, step_fly_tension [ns] (N); step_tip_velocity, step_fly_velocity [ns, 2].
    s [nn] arc length from the rod tip; wall_time (s) of the stepping.
    """

    t: np.ndarray
    s: np.ndarray
    x: np.ndarray
    z: np.ndarray
    tension: np.ndarray
    shear: np.ndarray
    curvature: np.ndarray
    tip_velocity: np.ndarray
    fly_velocity: np.ndarray
    rod_tip_force: np.ndarray
    dt: np.ndarray
    iterations: np.ndarray
    step_t: np.ndarray
    step_dt: np.ndarray
    step_iterations: np.ndarray
    step_retries: np.ndarray
    step_factorizations: np.ndarray
    step_tip_tension: np.ndarray
    step_fly_tension: np.ndarray
    step_tip_velocity: np.ndarray
    step_fly_velocity: np.ndarray
    wall_time: float

    def arrays(self) -> dict[str, np.ndarray]:
        """Every field as an array, for ``np.savez``."""
        return {k: np.asarray(v) for k, v in self.__dict__.items()}


_FRAME = ("x", "z", "tension", "shear", "curvature", "tip_velocity", "fly_velocity",
          "rod_tip_force", "dt", "iterations")  # fmt: skip


def run_cast(
    sim: Simulator,
    rod_tip: RodTipMotion,
    duration: float,
    interval: float,
    progress: Callable[[float], None] | None = None,
) -> CastResult:
    """Run ``sim`` from its current state for ``duration`` s, recording every ``interval`` s.

    ``progress`` is called with the simulated time after each frame.
    """
    n_frames = int(np.floor(duration / interval + 1e-9)) + 1
    frame_times = np.minimum(np.arange(n_frames) * interval, duration)
    if frame_times[-1] < duration - 1e-12:
        frame_times = np.append(frame_times, duration)
    frames: dict[str, list] = {k: [] for k in _FRAME}
    steps: dict[str, list] = {k: [] for k in ("t", "dt", "it", "re", "fa", "tt", "ft", "tv", "fv")}
    times = []
    wall0 = time.perf_counter()
    for t_frame in frame_times:
        while sim.time < t_frame - 1e-12:
            rep = sim.step(rod_tip, t_frame)
            tip_v, fly_v = sim.end_velocities()
            for key, value in zip(
                steps,
                (rep.t, rep.dt, rep.iterations, rep.retries, rep.factorizations,
                 sim.y[0, F1], sim.y[-1, F1], tip_v, fly_v),
                strict=True,
            ):  # fmt: skip
                steps[key].append(value)
        snap = sim.snapshot()
        times.append(snap.t)
        for key in _FRAME:
            frames[key].append(getattr(snap, key))
        if progress is not None:
            progress(snap.t)
    wall = time.perf_counter() - wall0
    return CastResult(
        t=np.array(times),
        s=sim.model.grid.s.copy(),
        **{k: np.array(v) for k, v in frames.items()},
        step_t=np.array(steps["t"]),
        step_dt=np.array(steps["dt"]),
        step_iterations=np.array(steps["it"], dtype=int),
        step_retries=np.array(steps["re"], dtype=int),
        step_factorizations=np.array(steps["fa"], dtype=int),
        step_tip_tension=np.array(steps["tt"]),
        step_fly_tension=np.array(steps["ft"]),
        step_tip_velocity=np.array(steps["tv"]).reshape(-1, 2),
        step_fly_velocity=np.array(steps["fv"]).reshape(-1, 2),
        wall_time=wall,
    )
