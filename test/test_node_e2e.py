"""The live node's end-to-end benchmark (benchmarks/node_e2e.py) on a short piece of the
benchmark bag: its machinery, not its timings."""

from __future__ import annotations

import math
from pathlib import Path

from test_ros_helpers import run_benchmark


def test_short_piece_measures_lag_memory_and_recording(tmp_path: Path) -> None:
    """The first 0.4 s of bags/benchmark replayed in real time into flycast_node (its own
    process, node.yaml, rerun recording on). What is asserted, and why:

    * the script's exit status is 0 and the node's is 0 with no traceback (it ran and
      stopped cleanly on SIGINT), and line states of the cast arrived (so the lag below is
      not vacuous);
    * every lag is finite and non-negative, and the part up to the node's publication (its
      DDS source timestamp) is non-negative and at most the whole: the driver's publish
      times, the receipt times and the source timestamps are on one clock, and a line state
      cannot be received before the input it belongs to was published;
    * resident memory was read at start and end (positive, peak >= current);
    * the rerun recording reads back with line frames;
    * the table is printed, and a piece of the bag writes no results file.

    No timing is asserted (real-time factor, lag size, skipped input, solver failures):
    they depend on the machine and its load, and the full run is where they are measured.
    """
    proc, s = run_benchmark("node_e2e.py", "--duration", "0.4", numbers=tmp_path / "e2e.json",
                            timeout=90)  # fmt: skip
    assert s["node_exit_status"] == 0 and not s["node_traceback"]
    assert s["states_of_cast"] > 0 and s["states_received"] >= s["states_of_cast"]
    assert len(s["lag_series"]) == s["states_of_cast"]
    for _, lag, published in s["lag_series"]:
        assert math.isfinite(lag) and lag >= 0.0
        assert 0.0 <= published <= lag
    assert all(math.isfinite(v) and v >= 0.0 for v in s["lag"].values())
    assert s["lag"]["p50"] <= s["lag"]["p99"] <= s["lag"]["max"]
    assert 0 < s["rss_start"] <= s["hwm_start"] and 0 < s["rss_end"] <= s["hwm_end"]
    assert s["recording_frames"] > 0 and not s["recording_error"]
    assert s["input_messages"] == 201  # 0.4 s at 500 Hz, both ends included
    assert "| quantity | measured | target | met |" in proc.stdout
    assert "lag behind the input" in proc.stdout and "node_e2e.md" not in proc.stdout
