"""``flycast_sim SCENARIO.yaml --out result.npz [--set key=value ...]``: one cast, offline."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from flycast_ros.config.scenario import (
    ScenarioError,
    build_simulator,
    load_scenario,
    parse_override,
)
from flycast_ros.core.cast import run_cast
from flycast_ros.core.simulation import SolverFailure


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flycast_sim", description=__doc__)
    parser.add_argument("scenario", help="scenario YAML file (see msg_configs/)")
    parser.add_argument("--out", default="out/result.npz", help="result file (.npz)")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set solver.ds=0.01 (repeatable)",
    )  # fmt: skip
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


class ProgressBar:
    """A one-line progress bar on stderr: simulated time against the cast's duration."""

    def __init__(self, duration: float, width: int = 40) -> None:
        self.duration, self.width = duration, width

    def __call__(self, t: float) -> None:
        done = int(self.width * min(1.0, t / self.duration))
        bar = "#" * done + "-" * (self.width - done)
        sys.stderr.write(f"\r[{bar}] {t:6.3f} / {self.duration:.3f} s")
        if done == self.width:
            sys.stderr.write("\n")
        sys.stderr.flush()


def main(argv: list[str] | None = None) -> int:
    """Run the scenario and write the result; exit status 2 on a bad scenario, 1 on failure."""
    args = _parser().parse_args(argv)
    try:
        overrides = dict(parse_override(text) for text in args.overrides)
        scenario = load_scenario(args.scenario, overrides)
    except ScenarioError as exc:
        print(f"flycast_sim: {exc}", file=sys.stderr)
        return 2
    sim = build_simulator(scenario)
    progress = None if args.quiet else ProgressBar(scenario.duration)
    try:
        result = run_cast(
            sim, scenario.rod_tip, scenario.duration, scenario.get("output.interval"), progress
        )
    except SolverFailure as exc:
        print(f"\nflycast_sim: {exc}", file=sys.stderr)
        return 1
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **result.arrays())
    peak = float(np.max(result.step_tip_tension)) if result.step_t.size else 0.0
    print(
        f"{scenario.name}: {result.t[-1]:.3f} s simulated in {result.wall_time:.2f} s wall "
        f"({result.t[-1] / result.wall_time:.2f}x real time), {result.step_t.size} steps, "
        f"{int(result.step_iterations.sum())} Newton iterations, peak rod-tip tension "
        f"{peak:.3f} N -> {out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
