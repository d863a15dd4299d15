"""The rerun log (flycast_ros/viz/rerun_log.py): a flycast_sim recording read back, the live path,
the colour scale, the sinks and the logging cost."""

import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from flycast_ros.cli.sim import main as flycast_sim
from flycast_ros.core.loop import loop_history
from flycast_ros.viz.rerun_log import (
    COMPRESSION_RGB_U8,
    DEFAULT_CONNECT_URL,
    DEFAULT_RRD,
    RESET_GAP,
    SERIES,
    CastLogger,
    LoopTracker,
    parse_sink,
    read_recording,
    segment_tension,
    tension_colours_u8,
)

BENCHMARK = Path(__file__).resolve().parents[1] / "msg_configs" / "benchmark.yaml"
NS = 1e-9
F32 = dict(rtol=1e-6, atol=2e-6)  # positions are stored as float32 by rerun


def unpack_rgb(packed) -> np.ndarray:
    """rerun's packed 0xRRGGBBAA colours [n] -> RGB [n, 3]."""
    packed = np.asarray(packed, dtype=np.uint64)
    return np.stack([(packed >> s) & 0xFF for s in (24, 16, 8)], -1).astype(np.uint8)


def seconds(table) -> np.ndarray:
    return np.array(table["sim_time"], dtype=float) * NS


def scalars(table) -> np.ndarray:
    return np.array([v[0] for v in table["Scalars:scalars"]])


@pytest.fixture(scope="module")
def benchmark(tmp_path_factory):
    """The benchmark cast (ds = 0.05 m) by flycast_sim: (npz arrays, recording tables, path)."""
    out = tmp_path_factory.mktemp("benchmark")
    npz, rrd = out / "benchmark.npz", out / "benchmark.rrd"
    argv = [str(BENCHMARK), "--set", "solver.ds=0.05", "--out", str(npz), "--rrd", str(rrd)]
    assert flycast_sim([*argv, "--quiet"]) == 0
    data = dict(np.load(npz))
    return data, read_recording(rrd), rrd


def test_recording_holds_every_entity_over_the_whole_cast(benchmark):
    data, rec, _ = benchmark
    for path in ("cast/line", "cast/rod_tip", "cast/fly", "cast/rod_tip_trail", "cast/loop_front"):
        assert path in rec, path
    for path in SERIES:
        assert path in rec, path
    duration = data["t"][-1]
    assert abs(duration - 1.13) < 1e-12
    for path in ("cast/line", "cast/rod_tip", "cast/fly", *STEP_SERIES):
        t = seconds(rec[path])
        assert abs(t[0]) <= NS and abs(t[-1] - duration) <= NS, path


def test_line_and_points_equal_the_npz_frames(benchmark):
    data, rec, _ = benchmark
    t, x, z, tension = data["t"], data["x"], data["z"], data["tension"]
    nt, nn = x.shape
    line = rec["cast/line"]
    np.testing.assert_allclose(seconds(line), t, atol=NS)
    step_index = np.searchsorted(data["step_t"], t + 1e-12, side="right")
    np.testing.assert_array_equal(line["step"], step_index)
    assert len(line["LineStrips2D:strips"]) == nt
    for i in range(nt):
        strips = np.array(line["LineStrips2D:strips"][i])  # [nn - 1, 2, 2]
        assert strips.shape == (nn - 1, 2, 2)
        # drawing coordinates (x, -z): rerun's 2-D y points down
        np.testing.assert_allclose(strips[:, 0, 0], x[i, :-1], **F32)
        np.testing.assert_allclose(strips[:, 1, 0], x[i, 1:], **F32)
        np.testing.assert_allclose(strips[:, 0, 1], -z[i, :-1], **F32)
        np.testing.assert_allclose(strips[:, 1, 1], -z[i, 1:], **F32)
        colours = unpack_rgb(line["LineStrips2D:colors"][i])
        np.testing.assert_array_equal(colours, tension_colours_u8(segment_tension(tension[i])))
    for path, node in (("cast/rod_tip", 0), ("cast/fly", -1)):
        pos = np.array([p[0] for p in rec[path]["Points2D:positions"]])
        np.testing.assert_allclose(seconds(rec[path]), t, atol=NS)
        np.testing.assert_allclose(pos[:, 0], x[:, node], **F32)
        np.testing.assert_allclose(pos[:, 1], -z[:, node], **F32)
    # the trail at the last frame is the rod tip's whole path
    trail = rec["cast/rod_tip_trail"]
    assert abs(seconds(trail)[-1] - t[-1]) <= NS
    path = np.array(trail["LineStrips2D:strips"][-1][0])
    np.testing.assert_allclose(path[:, 0], x[:, 0], **F32)
    np.testing.assert_allclose(path[:, 1], -z[:, 0], **F32)
    # the line's colours do show compression somewhere in this cast
    assert (tension < 0).any()


STEP_SERIES = {
    "tension/rod_tip": ("tension", lambda f: f[:, 0], "step_tip_tension", lambda s: s),
    "tension/fly": ("tension", lambda f: f[:, -1], "step_fly_tension", lambda s: s),
    "velocity/rod_tip/vx": ("tip_velocity", lambda f: f[:, 0], "step_tip_velocity", lambda s: s[:, 0]),  # noqa: E501
    "velocity/rod_tip/vz": ("tip_velocity", lambda f: f[:, 1], "step_tip_velocity", lambda s: s[:, 1]),  # noqa: E501
    "velocity/fly/vx": ("fly_velocity", lambda f: f[:, 0], "step_fly_velocity", lambda s: s[:, 0]),
    "velocity/fly/vz": ("fly_velocity", lambda f: f[:, 1], "step_fly_velocity", lambda s: s[:, 1]),
    "solver/dt": ("dt", lambda f: f, "step_dt", lambda s: s),
    "solver/iterations": ("iterations", lambda f: f, "step_iterations", lambda s: s),
}  # fmt: skip


@pytest.mark.parametrize("path", sorted(STEP_SERIES))
def test_series_equal_the_npz_at_t0_and_every_step(benchmark, path):
    data, rec, _ = benchmark
    frame_key, frame_pick, step_key, step_pick = STEP_SERIES[path]
    expected = np.concatenate(
        ([frame_pick(data[frame_key])[0]], step_pick(data[step_key]).astype(float))
    )
    table = rec[path]
    np.testing.assert_allclose(seconds(table), np.concatenate(([0.0], data["step_t"])), atol=NS)
    np.testing.assert_array_equal(table["step"], np.arange(data["step_t"].size + 1))
    np.testing.assert_array_equal(scalars(table), expected)  # float64, exactly


def test_loop_metrics_equal_the_core_on_the_npz(benchmark):
    data, rec, _ = benchmark
    hist = loop_history(data["t"], data["s"], data["x"], data["z"], data["curvature"])
    assert hist.exists.any() and np.isfinite(hist.turnover_time)
    for name in ("front_x", "height", "forward_speed"):
        values = getattr(hist, name)
        ok = np.isfinite(values)
        table = rec[f"loop/{name}"]
        np.testing.assert_allclose(seconds(table), data["t"][ok], atol=NS)
        np.testing.assert_array_equal(scalars(table), values[ok])
    turnover = rec["loop/turnover_time"]
    np.testing.assert_array_equal(scalars(turnover), [hist.turnover_time])
    assert abs(seconds(turnover)[0] - hist.turnover_time) <= NS
    front = rec["cast/loop_front"]
    drawn = np.array([p is not None for p in front["Points2D:positions"]])
    np.testing.assert_array_equal(drawn, hist.exists)  # cleared while there is no loop
    texts = [v[0] for v in rec["events"]["TextLog:text"]]
    assert any("loop formed" in s for s in texts) and any("turned over" in s for s in texts)


def test_recording_opens_with_the_blueprint(benchmark):
    _, _, rrd = benchmark
    reader = RrdReader(rrd)
    assert reader.recordings() and reader.blueprints()
    entities = {chunk.entity_path for chunk in reader.stream(store=reader.blueprints()[-1])}
    assert any(e.startswith("/view/") for e in entities)
    assert any(e.startswith("/container/") for e in entities)


class Frames:
    """The npz frames as LineSnapshot-like objects."""

    def __init__(self, data):
        self.data = data

    def __iter__(self):
        d = self.data
        for i in range(d["t"].size):
            yield SimpleNamespace(
                t=float(d["t"][i]), s=d["s"], x=d["x"][i], z=d["z"][i], tension=d["tension"][i],
                curvature=d["curvature"][i], tip_velocity=d["tip_velocity"][i],
                fly_velocity=d["fly_velocity"][i], dt=float(d["dt"][i]),
                iterations=int(d["iterations"][i]),
            )  # fmt: skip


def test_live_path_logs_frames_and_tracks_the_loop_like_the_core(benchmark, tmp_path):
    data, _, _ = benchmark
    rrd = tmp_path / "live.rrd"
    with CastLogger(rrd=rrd, rate=None) as logger:
        for frame in Frames(data):
            logger.log_frame(frame)
    rec = read_recording(rrd)
    t = data["t"]
    np.testing.assert_allclose(seconds(rec["cast/line"]), t, atol=NS)
    np.testing.assert_array_equal(scalars(rec["tension/rod_tip"]), data["tension"][:, 0])
    np.testing.assert_array_equal(scalars(rec["velocity/fly/vz"]), data["fly_velocity"][:, 1])
    np.testing.assert_array_equal(scalars(rec["solver/iterations"]), data["iterations"])
    hist = loop_history(t, data["s"], data["x"], data["z"], data["curvature"])
    for name in ("front_x", "height", "forward_speed"):
        values = getattr(hist, name)
        np.testing.assert_array_equal(scalars(rec[f"loop/{name}"]), values[np.isfinite(values)])
    np.testing.assert_array_equal(scalars(rec["loop/turnover_time"]), [hist.turnover_time])


def test_rate_limits_the_frames_and_reset_continues_the_timeline(benchmark, tmp_path):
    data, _, _ = benchmark
    rrd = tmp_path / "rate.rrd"
    with CastLogger(rrd=rrd, rate=30.0) as logger:
        logged = [logger.maybe_log_frame(f) for f in Frames(data)]
        first = next(iter(Frames(data)))
        assert logger.maybe_log_frame(first)  # time went back: a new cast
    rec = read_recording(rrd)
    times = seconds(rec["cast/line"])
    # frames every 0.01 s at 30 Hz: every 4th frame (0, 0.04, 0.08, ...)
    np.testing.assert_array_equal(np.nonzero(logged)[0], np.arange(0, data["t"].size, 4))
    np.testing.assert_allclose(times[:-1], data["t"][::4], atol=NS)
    # the new cast starts RESET_GAP after the last logged frame of the old one
    assert abs(times[-1] - (data["t"][::4][-1] + RESET_GAP)) <= 2 * NS
    assert any("new cast" in v[0] for v in rec["events"]["TextLog:text"])


def test_tension_colour_scale_is_fixed_with_compression_blue():
    rgb = tension_colours_u8(np.array([-0.5, -1e-9, 0.0, 1.0, 2.0, 5.0]))
    np.testing.assert_array_equal(
        rgb,
        [
            COMPRESSION_RGB_U8,
            COMPRESSION_RGB_U8,
            (0, 255, 0),
            (255, 255, 0),
            (255, 0, 0),
            (255, 0, 0),
        ],
    )
    np.testing.assert_array_equal(
        tension_colours_u8(np.array([0.5]), full_scale=1.0), [(255, 255, 0)]
    )
    with pytest.raises(ValueError):
        tension_colours_u8(np.zeros(1), full_scale=0.0)


def test_parse_sink(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert parse_sink("none").empty and parse_sink("").empty
    assert parse_sink("auto").rrd == DEFAULT_RRD and not parse_sink("auto").spawn
    monkeypatch.setenv("DISPLAY", ":0")
    assert parse_sink("auto").spawn and parse_sink("auto").rrd is None
    spec = parse_sink("rrd:out/a.rrd, connect")
    assert spec.rrd == "out/a.rrd" and spec.connect == DEFAULT_CONNECT_URL and not spec.spawn
    assert parse_sink("connect:rerun+http://10.0.0.2:9876/proxy").connect.endswith(":9876/proxy")
    with pytest.raises(ValueError, match="unknown rerun sink"):
        parse_sink("webviewer")
    assert CastLogger.from_sink("none") is None
    with pytest.raises(ValueError, match="no rerun sink"):
        CastLogger()


def test_flycast_sim_without_rerun_options_writes_no_recording(tmp_path):
    scenario = tmp_path / "short.yaml"
    scenario.write_text("duration: 0.05\nsolver: {ds: 0.25}\noutput: {interval: 0.01}\n")
    assert flycast_sim([str(scenario), "--out", str(tmp_path / "r.npz"), "--quiet"]) == 0
    assert not list(tmp_path.glob("*.rrd"))
    rrd = tmp_path / "sub" / "r.rrd"
    argv = [str(scenario), "--out", str(tmp_path / "r.npz"), "--rrd", str(rrd), "--quiet"]
    assert flycast_sim(argv) == 0 and rrd.stat().st_size > 0


@pytest.mark.parametrize("nodes", [101, 501])
def test_logging_cost_per_frame(tmp_path, capsys, nodes):
    """One live frame (line, points, trail, loop, 8 series) must cost far less than a frame
    period: the node logs at ``rate`` (30 Hz by default), so 33 ms of real time per frame."""
    rng = np.random.default_rng(0)
    s = np.linspace(0.0, 5.0, nodes)
    rrd = tmp_path / "cost.rrd"
    n = 300
    with CastLogger(rrd=rrd, rate=None, trail_length=2000) as logger:
        frames = []
        for i in range(n):
            x = np.linspace(-5.0, 0.0, nodes) + 0.02 * i
            frames.append(SimpleNamespace(
                t=i / 30, s=s, x=x, z=0.1 * np.sin(s + i), tension=rng.normal(0.3, 0.3, nodes),
                curvature=rng.normal(0, 1, nodes), tip_velocity=np.array([1.0, 0.0]),
                fly_velocity=np.array([0.5, 0.1]), dt=1e-3, iterations=3,
            ))  # fmt: skip
        wall0 = time.perf_counter()
        for frame in frames:
            logger.log_frame(frame)
        per_frame = (time.perf_counter() - wall0) / n
        wall0 = time.perf_counter()
        logger.flush()
        flush = time.perf_counter() - wall0
    with capsys.disabled():
        print(
            f"\n[rerun logging cost] {nodes} nodes: {1e3 * per_frame:.2f} ms per frame "
            f"({100 * per_frame * 30:.1f}% of real time at 30 frames/s), flush of {n} frames "
            f"{1e3 * flush:.0f} ms"
        )
    assert per_frame < 0.010  # < 30% of a 30 Hz frame period even on a loaded CI machine


def test_logger_into_a_given_recording_stream():
    rec = rr.RecordingStream("flycast_ros_test")
    stream = rec.memory_recording()
    logger = CastLogger(recording=rec)
    frame = next(iter(Frames({
        "t": np.array([0.0]), "s": np.linspace(0, 1, 3), "x": np.array([[0.0, -0.5, -1.0]]),
        "z": np.zeros((1, 3)), "tension": np.zeros((1, 3)), "curvature": np.zeros((1, 3)),
        "tip_velocity": np.zeros((1, 2)), "fly_velocity": np.zeros((1, 2)), "dt": np.zeros(1),
        "iterations": np.zeros(1, dtype=int),
    })))  # fmt: skip
    assert not logger.log_frame(frame).exists
    rec.flush()
    assert len(stream.drain_as_bytes()) > 0


def test_loop_tracker_speed_needs_two_loops():
    tracker = LoopTracker()
    s = np.linspace(0, 1, 5)
    straight = (np.array([-1.0, -0.75, -0.5, -0.25, 0.0]), np.zeros(5))
    state, speed, turned = tracker.update(0.0, s, *straight, np.zeros(5))
    assert not state.exists and np.isnan(speed) and not turned
