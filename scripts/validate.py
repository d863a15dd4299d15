"""Run the validation casts, measure the paper's claims, draw the figures, write the table.

    python scripts/validate.py [--set solver.ds=0.01 ...] [--fresh]

Casts are cached in out/validation/<overrides>/ (pass --fresh after changing the core).
Figures go to docs/figures/, the claims table to docs/results/claims.md and, for the
scenarios' own settings (no --set), into docs/validation.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flycast_ros.analysis.claims import CASTS, measure_claims  # noqa: E402
from flycast_ros.config.scenario import build_simulator, load_scenario, parse_override  # noqa: E402
from flycast_ros.core.cast import run_cast  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIG7_TIMES = (0.65, 0.69, 0.74, 0.80, 0.86, 0.94, 1.03, 1.13)


def load_casts(overrides: dict, fresh: bool) -> dict[str, dict]:
    """Each validation cast's arrays, run now or read from out/validation/."""
    tag = "_".join(f"{k}={v}" for k, v in sorted(overrides.items())) or "default"
    cache = ROOT / "out/validation" / tag
    cache.mkdir(parents=True, exist_ok=True)
    casts = {}
    for name in CASTS:
        path = cache / f"{name}.npz"
        if fresh or not path.exists():
            scenario = load_scenario(ROOT / f"msg_configs/{name}.yaml", overrides)
            result = run_cast(build_simulator(scenario), scenario.rod_tip, scenario.duration, 0.01)
            np.savez_compressed(path, **result.arrays())
            print(f"{name}: {result.wall_time:.1f} s wall, {result.step_t.size} steps")
        casts[name] = dict(np.load(path))
    return casts


def _shapes(ax, cast: dict, times=FIG7_TIMES, title: str = "") -> None:
    for t in times:
        i = int(np.argmin(np.abs(cast["t"] - t)))
        ax.plot(cast["x"][i], cast["z"][i], lw=1, label=f"{cast['t'][i]:.2f} s")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, forward)")
    ax.set_ylabel("z (m, up)")
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=4)


def _ends(ax, cast: dict, key: str, label: str, style: str = "-") -> None:
    for k, comp in enumerate(("x", "z")):
        ax.plot(cast["step_t"], cast[key][:, k], style, lw=1, label=f"{label} v{comp}")


def _tip_tensions(ax, casts: dict[str, dict], names: tuple[str, str], figure: str) -> None:
    """Rod-tip tension of two casts, the first dashed."""
    for name, style in zip(names, ("--", "-"), strict=True):
        c = casts[name]
        ax.plot(c["step_t"], c["step_tip_tension"], style, lw=1, label=name.replace("_", " "))
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="t (s)", ylabel="rod-tip tension (N)", title=f"Rod-tip tension ({figure})")
    ax.legend()
    ax.grid(alpha=0.3)


def figures(casts: dict[str, dict], out: Path) -> list[str]:
    """Draw the paper's figures 7-15 from the casts; return the file names."""
    out.mkdir(parents=True, exist_ok=True)
    b = casts["benchmark"]
    made = []

    def save(fig, name: str) -> None:
        fig.tight_layout()
        fig.savefig(out / name, dpi=90)
        plt.close(fig)
        made.append(name)

    fig, ax = plt.subplots(figsize=(10, 3.5))
    _shapes(ax, b, title="Benchmark cast: line at the Figure 7 times")
    save(fig, "fig07_shapes.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    _ends(ax, b, "step_tip_velocity", "rod tip")
    _ends(ax, b, "step_fly_velocity", "fly end", "--")
    ax.set(xlabel="t (s)", ylabel="velocity (m/s)", title="End velocities (Figure 8)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "fig08_velocities.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(b["step_t"], b["step_tip_tension"], lw=1, label="rod tip")
    ax.plot(b["step_t"], b["step_fly_tension"], "--", lw=1, label="fly end")
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="t (s)", ylabel="tension (N)", title="End tensions (Figure 9)")
    ax.legend()
    ax.grid(alpha=0.3)
    save(fig, "fig09_tensions.png")

    fig, axes = plt.subplots(2, 1, figsize=(10, 6))
    _shapes(axes[0], casts["fly_off_no_gravity"], title="No fly, no gravity (Figure 10a)")
    _shapes(axes[1], casts["fly_on_no_gravity"], title="With fly, no gravity (Figure 10b)")
    save(fig, "fig10_fly_shapes.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    _ends(ax, casts["fly_off_no_gravity"], "step_fly_velocity", "no fly", "--")
    _ends(ax, casts["fly_on_no_gravity"], "step_fly_velocity", "with fly")
    ax.set(xlabel="t (s)", ylabel="velocity (m/s)", title="Fly-end velocities (Figure 11)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "fig11_fly_velocities.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    _tip_tensions(ax, casts, ("fly_off_no_gravity", "fly_on_no_gravity"), "Figure 12")
    save(fig, "fig12_fly_tension.png")

    fig, ax = plt.subplots(figsize=(8, 3))
    for name, style in (("path1", "--"), ("path2", "-")):
        tip = load_scenario(ROOT / f"msg_configs/{name}.yaml").rod_tip
        t = np.linspace(0, 0.75, 751)
        pos = np.array([tip.position(ti) for ti in t])
        ax.plot(pos[:, 0], pos[:, 1], style, label=name)
    ax.set(xlabel="x (m)", ylabel="z (m)", title="Rod-tip paths (Figure 13)")
    ax.legend()
    ax.grid(alpha=0.3)
    save(fig, "fig13_paths.png")

    fig, axes = plt.subplots(2, 1, figsize=(10, 6))
    _shapes(axes[0], casts["path1"], title="Path 1 (Figure 14a)")
    _shapes(axes[1], casts["path2"], title="Path 2 (Figure 14b)")
    save(fig, "fig14_path_shapes.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    _tip_tensions(ax, casts, ("path1", "path2"), "Figure 15")
    save(fig, "fig15_path_tension.png")
    return made


def claims_table(casts: dict[str, dict], overrides: dict) -> str:
    """Markdown table: claim, criterion, measured, holds."""
    rows = [
        f"Measured with overrides {overrides or 'none'} by `python scripts/validate.py`.",
        "",
        "| claim (paper) | criterion | measured | reproduced |",
        "|---|---|---|---|",
    ]
    for c in measure_claims(casts):
        rows.append(f"| {c.paper} | {c.criterion} | {c.measured} | {'yes' if c.holds else 'no'} |")
    return "\n".join(rows) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--fresh", action="store_true", help="rerun the casts")
    args = parser.parse_args()
    overrides = dict(parse_override(o) for o in args.overrides)
    casts = load_casts(overrides, args.fresh)
    figures(casts, ROOT / "docs/figures")
    table = claims_table(casts, overrides)
    (ROOT / "docs/results").mkdir(parents=True, exist_ok=True)
    (ROOT / "docs/results/claims.md").write_text(table)
    if not overrides:  # the scenarios' own settings: the table of docs/validation.md
        doc = ROOT / "docs/validation.md"
        text = doc.read_text()
        start, end = "<!-- claims:start -->\n", "<!-- claims:end -->"
        head, rest = text.split(start)
        doc.write_text(head + start + table + rest[rest.index(end) :])
    print(table)


if __name__ == "__main__":
    main()
