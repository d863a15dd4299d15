"""The finer live preview named in msg_configs/node.yaml through the soak's most violent snap,
on benchmarks/live_replay.py's fake clock (deterministic, no DDS)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

FINER_PREVIEW = ("scenario.solver.discretisation:=hermite_simpson",
                 "scenario.solver.time_scheme:=generalized_alpha",
                 "scenario.solver.rho_infinity:=0.3", "scenario.schedule.dt:=0.001",
                 "step_budget:=0.8")  # fmt: skip
"""The finer preview as node.yaml and the README name it."""

SNAP_FORCE_LIMIT = 50.0
"""N. The soak's published rod-tip forces stay near 2-3 N. Through the snap this preset's
largest step is 6.6 N at this cost, and 24.4 N at 0.4 ms an attempt, where the ticks fall
elsewhere in it (benchmarks/results/live_replay_alpha03_preview*.md); rho_infinity 0.5
climbs to 149-154 N on microsecond retries (live_replay_alpha_preview.md). The limit lies
between the two, with room for the spread of this preset's retries."""


def test_finer_preview_passes_the_snap_of_the_soak_without_a_reset(tmp_path: Path) -> None:
    """The soak's plan (seed 6) up to plan time 48.6 s at 0.6 ms of fake time per solver
    attempt. Its cast started at 47.73 s (33 m/s, the line lying ahead of the rod tip)
    snaps the line at 48.15 s: with rho_infinity 0.5 this step fails on 2 ms steps at every
    size down to 16 us and resets the line, and on 1 ms steps it passes only on 1 us
    retries at 154 N (benchmarks/results/live_replay_preview_2ms.md). Asserted: no solver
    failure, no reset, no input skipped, and no step's rod-tip force above
    :data:`SNAP_FORCE_LIMIT`; and, so that the pass is not vacuous, that the replay ran the
    preset's settings and stepped the line past the snap."""
    numbers = tmp_path / "replay.json"
    sets = [arg for pair in (("--set", s) for s in FINER_PREVIEW) for arg in pair]
    proc = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "live_replay.py"), "--cost", "0.0006",
         "--until", "48.6", *sets, "--json", str(numbers), "--out", str(tmp_path / "r.md")],
        env={**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"},
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, (proc.stdout, proc.stderr)
    result = json.loads(numbers.read_text())
    counts = result["counts"]
    assert result["solver"] == {"solver.discretisation": "hermite_simpson",
                                "solver.time_scheme": "generalized_alpha",
                                "solver.rho_infinity": 0.3, "solver.ds": 0.05,
                                "schedule.type": "fixed", "schedule.dt": 0.001}  # fmt: skip
    assert result["last_plan_time"] > 48.5  # the snap is at 48.15 s
    assert counts["solver_failures"] == 0 and counts["resets"] == 0, result["errors"]
    assert counts["skips"] == 0
    assert result["largest_step_force"] < SNAP_FORCE_LIMIT
