"""End to end in a real browser: a flycast_sim recording of the benchmark cast, served on
loopback by rerun's web viewer, opened in Debian's headless Chromium, screenshot once the line
is drawn; the picture must show the line's tension colours in the line view.

Skips only where Chromium is not installed (``apt-get install -y chromium``). Slow (about
1-2 minutes with software GL on a small machine); every wait is bounded and the viewer and
the browser are ended by process group (scripts/screenshot_rerun.py).
"""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from flycast_ros.cli.sim import main as flycast_sim

ROOT = Path(__file__).resolve().parents[1]
SPEC = importlib.util.spec_from_file_location("screenshot_rerun", ROOT / "scripts" / "screenshot_rerun.py")  # noqa: E501  # fmt: skip
shot_mod = importlib.util.module_from_spec(SPEC)
sys.modules.setdefault("screenshot_rerun", shot_mod)  # its dataclasses look the module up
SPEC.loader.exec_module(shot_mod)

CHROMIUM = shot_mod.find_chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="Chromium is not installed (Debian: apt-get install -y chromium); the rerun "
    "web-viewer screenshot test needs it",
)


def test_tension_colour_mask_knows_the_scale():
    from flycast_ros.viz.rerun_log import tension_colours_u8

    ramp = tension_colours_u8(np.array([-1.0, 0.0, 0.5, 1.0, 1.5, 2.0])).reshape(1, -1, 3)
    assert shot_mod.tension_scale_mask(ramp).all()
    others = np.array([[[255, 255, 255], [30, 30, 30], [160, 160, 160], [250, 190, 60]]])
    assert not shot_mod.tension_scale_mask(others).any()  # background, trail, plot colours


def test_benchmark_recording_draws_its_line_in_headless_chromium(tmp_path, capsys):
    npz, rrd = tmp_path / "benchmark.npz", tmp_path / "benchmark.rrd"
    # Up to 0.55 s, in the stop (phase 2): the rod tip's deceleration compresses the line near
    # it, the rest is in tension. (Later frames of this coarse ds depend on the step sequence
    # the adaptive schedule happens to take: its time error is ~0.1 m after the stop.)
    argv = [str(ROOT / "msg_configs" / "benchmark.yaml"), "--set", "solver.ds=0.05",
            "--set", "duration=0.55", "--out", str(npz), "--rrd", str(rrd), "--quiet"]  # fmt: skip
    assert flycast_sim(argv) == 0
    work = tmp_path / "browser"
    work.mkdir()
    try:
        shot = shot_mod.screenshot_rrd(rrd, 1600, 1000, timeout=240.0, workdir=work)
    except TimeoutError as exc:
        logs = {p.name: p.read_text(errors="replace")[-2000:] for p in work.glob("*.log")}
        pytest.fail(f"{exc}\n{logs}")
    (tmp_path / "screenshot.png").write_bytes(shot.png)
    rgb = shot_mod.decode_png(shot.png)
    assert rgb.shape == (1000, 1600, 3)
    check = shot_mod.line_drawn(rgb)
    assert check.drawn, check
    # The line's colours are where the line is: in the line view, not spread over the page.
    y0, y1, x0, x1 = check.region
    mask = shot_mod.tension_scale_mask(rgb)
    assert mask[y0:y1, x0:x1].sum() > 0.9 * mask.sum()
    # More than one colour of the scale: at 0.55 s the rod-tip end is compressed (blue, down
    # to -0.05 N over a fifth of the line) and the rest in tension (green..yellow).
    region = rgb[y0:y1, x0:x1][mask[y0:y1, x0:x1]].astype(int)
    greenish = (region[:, 1] >= 215) & (region[:, 2] <= 40)
    blue = region[:, 2] >= 240
    assert greenish.sum() >= 50 and blue.sum() >= 20
    with capsys.disabled():
        print(
            f"\n[rerun browser] line drawn after {shot.seconds:.0f} s ({shot.attempts} "
            f"screenshots): {check.pixels} tension-coloured pixels over "
            f"{100 * check.width_fraction:.0f}% of the view width"
        )
