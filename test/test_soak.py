"""The soak script of issue 6 (benchmarks/soak.py) in its short mode: 18 s of
randomised casts at 500 Hz with injected faults, flycast_node as its own process."""

from __future__ import annotations

import math
from pathlib import Path

from test_ros_helpers import run_benchmark


def test_short_soak_publishes_only_finite_and_exits_cleanly(tmp_path: Path) -> None:
    """What is asserted, and why:

    * the script's exit status is 0 and the node's exit status is 0 with no traceback in
      its log (it ran the whole time and stopped cleanly on SIGINT);
    * zero non-finite values in every line/state, line/rod_tip_force and line/marker
      message received, and line states received > 0 (so the zero is not vacuous);
    * the injected faults reached the node: it dropped NaN samples as non-finite and
      reordered ones as late (otherwise the run would not test the fault rules);
    * resident memory is reported (start, end, growth %), finite and positive. The 10 %
      growth target of the full 5-minute soak is NOT asserted here: 18 s is mostly warm-up
      (DDS discovery buffers, first-use allocations of the solver, Python's allocator
      settling), and the 300 s run in benchmarks/results/soak.md is where it is measured.
    * the markdown table is written where ``--out`` says (a short run writes nowhere else).

    The real-time factor is reported but not asserted: it depends on the machine's load
    (the overload policy skips input when the node cannot keep pace, by design).
    """
    out = tmp_path / "soak.md"
    proc, s = run_benchmark("soak.py", "--short", "--out", str(out),
                            numbers=tmp_path / "soak.json", timeout=120)  # fmt: skip
    assert s["node_exit_status"] == 0 and not s["node_traceback"]
    assert s["states_received"] > 0 and s["forces_received"] > 0
    assert s["non_finite_total"] == 0, s["non_finite_received"]
    assert s["published_by_driver"] > 0.9 * s["input_seconds"] * 500
    assert s["input_non_finite"] > 0 and s["input_late"] > 0
    for key in ("rss_start_mib", "rss_end_mib"):
        assert math.isfinite(s[key]) and s[key] > 0
    assert math.isfinite(s["rss_growth_percent"])
    assert "memory growth" in proc.stdout and "non-finite values received" in proc.stdout
    text = out.read_text()
    assert text.startswith("# Soak run") and "| **non-finite values received**" in text
