"""Screenshot a rerun recording in rerun's web viewer, in headless Chromium over DevTools.

    .venv/bin/python scripts/screenshot_rerun.py out/benchmark.rrd docs/figures/rerun_benchmark.png

The recording is served on loopback (``rerun --serve-web FILE --bind 127.0.0.1``), opened in
Debian's ``chromium`` (headless, software GL: ``--use-gl=angle --use-angle=swiftshader``) and
driven over the DevTools protocol (a small websocket client on plain sockets, no extra
package). Screenshots are taken every ``--poll`` s until the line view shows the line's tension
colours (:func:`line_drawn`), then the last one is saved. Every wait has a deadline; the
viewer and the browser run in their own process groups and the groups are ended on exit.
Also used by test/test_rerun_browser.py.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import io
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
CHROMIUM_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-dev-shm-usage",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-extensions",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--mute-audio",
    "--hide-scrollbars",
)


def find_chromium() -> str | None:
    """The path of a Chromium binary on PATH, or None."""
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def rerun_executable() -> str:
    """The ``rerun`` launcher next to this Python (the venv's), else the one on PATH."""
    here = Path(sys.executable).with_name("rerun")
    return str(here) if here.exists() else (shutil.which("rerun") or "rerun")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_http(url: str, deadline: float) -> bytes:
    """GET ``url`` until it answers 200 or the (monotonic) deadline passes."""
    last: Exception | None = None
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=2.0) as reply:
                return reply.read()
        except OSError as exc:
            last = exc
            time.sleep(0.2)
    raise TimeoutError(f"{url} did not answer in time ({last})")


@contextlib.contextmanager
def process_group(cmd: list[str], log: Path) -> Iterator[subprocess.Popen]:
    """Run ``cmd`` in a new session (its own process group), output to ``log``; on exit end
    the whole group (SIGTERM, then SIGKILL after 5 s): the rerun launcher leaves its viewer
    binary running when only the launcher is killed."""
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            cmd, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True,
        )  # fmt: skip
    try:
        yield proc
    finally:
        for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, sig)
            try:
                proc.wait(timeout=wait)
                break
            except subprocess.TimeoutExpired:
                continue
        # The group may outlive its leader: make sure nothing of it is left.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


# --------------------------------------------------------------------------------------------
# A minimal websocket client (RFC 6455): text frames, client masking, fragments, ping/pong.


class WebSocket:
    def __init__(self, url: str, timeout: float = 30.0) -> None:
        u = urllib.parse.urlparse(url)
        self.sock = socket.create_connection((u.hostname, u.port or 80), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET {u.path or '/'} HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\n"
                "Upgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise ConnectionError("websocket handshake: connection closed")
            head += chunk
        head, self._buf = head.split(b"\r\n\r\n", 1)
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise ConnectionError(f"websocket handshake refused: {head[:200]!r}")

    def _exact(self, n: int) -> bytes:
        while len(self._buf) < n:
            chunk = self.sock.recv(max(65536, n - len(self._buf)))
            if not chunk:
                raise ConnectionError("websocket closed")
            self._buf += chunk
        out, self._buf = self._buf[:n], self._buf[n:]
        return out

    def _send_frame(self, opcode: int, payload: bytes) -> None:
        n = len(payload)
        if n < 126:
            header = struct.pack("!BB", 0x80 | opcode, 0x80 | n)
        elif n < 1 << 16:
            header = struct.pack("!BBH", 0x80 | opcode, 0x80 | 126, n)
        else:
            header = struct.pack("!BBQ", 0x80 | opcode, 0x80 | 127, n)
        mask = os.urandom(4)
        data = np.frombuffer(payload, np.uint8) ^ np.resize(np.frombuffer(mask, np.uint8), n)
        self.sock.sendall(header + mask + data.tobytes())

    def send(self, text: str) -> None:
        self._send_frame(0x1, text.encode())

    def recv(self) -> str:
        parts: list[bytes] = []
        while True:
            b0, b1 = self._exact(2)
            opcode, n = b0 & 0x0F, b1 & 0x7F
            if n == 126:
                (n,) = struct.unpack("!H", self._exact(2))
            elif n == 127:
                (n,) = struct.unpack("!Q", self._exact(8))
            mask = self._exact(4) if b1 & 0x80 else None
            payload = self._exact(n)
            if mask:
                payload = (np.frombuffer(payload, np.uint8) ^ np.resize(np.frombuffer(mask, np.uint8), n)).tobytes()  # noqa: E501  # fmt: skip
            if opcode == 0x8:
                raise ConnectionError("websocket closed by the browser")
            if opcode == 0x9:
                self._send_frame(0xA, payload)
                continue
            if opcode == 0xA:
                continue
            parts.append(payload)
            if b0 & 0x80:
                return b"".join(parts).decode()

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._send_frame(0x8, b"")
        self.sock.close()


class DevTools:
    """Chrome DevTools protocol over one page's websocket: ``call(method, **params)``."""

    def __init__(self, ws_url: str, timeout: float = 60.0) -> None:
        self.ws = WebSocket(ws_url, timeout)
        self._id = 0

    def call(self, method: str, **params):
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def close(self) -> None:
        self.ws.close()


# --------------------------------------------------------------------------------------------
# The picture check


def tension_scale_mask(rgb: np.ndarray) -> np.ndarray:
    """Pixels [h, w] whose colour lies on the tension scale of flycast_ros.viz.rerun_log:
    green -> yellow -> red (blue 0, the larger of red and green 255) or compression blue."""
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    on_ramp = (b <= 40) & (np.maximum(r, g) >= 215) & (np.abs(r - g) <= 255)
    compression = (np.abs(r - 51) <= 25) & (np.abs(g - 102) <= 25) & (b >= 240)
    return on_ramp | compression


@dataclass
class Check:
    drawn: bool
    pixels: int  # tension-coloured pixels in the line view
    width_fraction: float  # their horizontal extent / the region's width
    outside: int  # tension-coloured pixels below the line view (the plots)
    region: tuple[int, int, int, int]  # y0, y1, x0, x1 of the line view


def line_drawn(rgb: np.ndarray, min_pixels: int = 150, min_width: float = 0.15) -> Check:
    """Is the line drawn in the line view? The blueprint puts the line view across the top
    half of the viewport (below the top bar), the plots in the half below. The line is drawn
    when at least ``min_pixels`` pixels there carry tension colours and they spread over at
    least ``min_width`` of the view's width."""
    h, w = rgb.shape[:2]
    y0, y1, x0, x1 = int(0.05 * h), int(0.47 * h), int(0.01 * w), int(0.99 * w)
    mask = tension_scale_mask(rgb)
    inside = mask[y0:y1, x0:x1]
    cols = np.nonzero(inside.any(axis=0))[0]
    width = (cols[-1] - cols[0] + 1) / (x1 - x0) if cols.size else 0.0
    pixels = int(inside.sum())
    return Check(
        pixels >= min_pixels and width >= min_width,
        pixels,
        float(width),
        int(mask[int(0.55 * h) :, :].sum()),
        (y0, y1, x0, x1),
    )


def find_time_track(rgb: np.ndarray) -> tuple[int, int, int] | None:
    """The time panel's track at the bottom of the viewport: (y, x0, x1) of the longest run
    of dark pixels in the bottom 5% of rows, if it spans at least 40% of the width."""
    h, w = rgb.shape[:2]
    best = None
    for y in range(int(0.95 * h), h):
        dark = np.concatenate(([0], (rgb[y].astype(int).sum(axis=1) < 600).astype(int), [0]))
        edges = np.flatnonzero(np.diff(dark))
        for x0, x1 in zip(edges[::2], edges[1::2], strict=True):
            if best is None or x1 - x0 > best[2] - best[1]:
                best = (y, int(x0), int(x1) - 1)
    return best if best is not None and best[2] - best[1] >= 0.4 * w else None


def decode_png(data: bytes) -> np.ndarray:
    from PIL import Image

    with Image.open(io.BytesIO(data)) as im:
        return np.asarray(im.convert("RGB"))


# --------------------------------------------------------------------------------------------
# The whole thing


@dataclass
class Shot:
    png: bytes
    check: Check
    seconds: float  # from navigation to the accepted screenshot
    attempts: int


def screenshot_rrd(
    rrd: str | os.PathLike,
    width: int = 1600,
    height: int = 1000,
    timeout: float = 150.0,
    poll: float = 2.0,
    settle: float = 3.0,
    chromium: str | None = None,
    workdir: str | os.PathLike | None = None,
    when: str | None = None,
    time_fraction: float | None = None,
) -> Shot:
    """Serve ``rrd``, open it in headless Chromium, screenshot it once the line is drawn.

    ``settle`` s after the first screenshot showing the line, one more is taken and returned
    (the viewer may still be laying out). Raises TimeoutError (with the last screenshot saved
    next to the logs) when the line is not drawn within ``timeout`` s. ``when``: the time to
    show, as the viewer's URL fragment reads it (``sim_time@0.8s``); None: the viewer's choice
    (the end of the recording). ``time_fraction``: once the line is drawn, click the time
    panel's track at this fraction of its length (0: start, 1: end) to show that time.
    """
    chromium = chromium or find_chromium()
    if chromium is None:
        raise FileNotFoundError("no chromium on PATH")
    deadline = time.monotonic() + timeout
    with contextlib.ExitStack() as stack:
        work = Path(workdir) if workdir else Path(stack.enter_context(tempfile.TemporaryDirectory()))  # noqa: E501  # fmt: skip
        web_port, grpc_port, cdp_port = free_port(), free_port(), free_port()
        stack.enter_context(
            process_group(
                [
                    rerun_executable(),
                    "--serve-web",
                    str(rrd),
                    "--bind",
                    "127.0.0.1",
                    "--web-viewer-port",
                    str(web_port),
                    "--port",
                    str(grpc_port),
                ],
                work / "rerun.log",
            )  # fmt: skip
        )
        wait_http(f"http://127.0.0.1:{web_port}/", deadline)
        stack.enter_context(
            process_group(
                [
                    chromium,
                    *CHROMIUM_FLAGS,
                    f"--remote-debugging-port={cdp_port}",
                    "--remote-debugging-address=127.0.0.1",
                    f"--user-data-dir={work / 'profile'}",
                    f"--window-size={width},{height}",
                    "about:blank",
                ],
                work / "chromium.log",
            )  # fmt: skip
        )
        wait_http(f"http://127.0.0.1:{cdp_port}/json/version", deadline)
        page = None
        while page is None and time.monotonic() < deadline:
            targets = json.loads(wait_http(f"http://127.0.0.1:{cdp_port}/json/list", deadline))
            page = next((t for t in targets if t.get("type") == "page"), None)
            if page is None:
                time.sleep(0.2)
        if page is None:
            raise TimeoutError("chromium opened no page")
        cdp = DevTools(page["webSocketDebuggerUrl"], timeout=max(5.0, timeout))
        stack.callback(cdp.close)
        cdp.call(
            "Emulation.setDeviceMetricsOverride",
            width=width, height=height, deviceScaleFactor=1, mobile=False,
        )  # fmt: skip
        source = f"rerun+http://127.0.0.1:{grpc_port}/proxy" + (f"#when={when}" if when else "")
        source = urllib.parse.quote(source, safe="")
        cdp.call("Page.navigate", url=f"http://127.0.0.1:{web_port}/?url={source}")
        start, attempts, last = time.monotonic(), 0, None
        drawn_at: float | None = None
        while time.monotonic() < deadline:
            time.sleep(poll)
            png = base64.b64decode(cdp.call("Page.captureScreenshot", format="png")["data"])
            attempts += 1
            check = line_drawn(decode_png(png))
            last = png
            if check.drawn:
                if drawn_at is None:
                    drawn_at = time.monotonic()
                    track = find_time_track(decode_png(png)) if time_fraction is not None else None
                    if track is not None:
                        y, x0, x1 = track
                        x = x0 + float(time_fraction) * (x1 - x0)
                        for kind in ("mousePressed", "mouseReleased"):
                            cdp.call(
                                "Input.dispatchMouseEvent", type=kind, x=x, y=y,
                                button="left", clickCount=1,
                            )  # fmt: skip
                        time_fraction = None  # once
                elif time.monotonic() - drawn_at >= settle:
                    return Shot(png, check, time.monotonic() - start, attempts)
            else:
                drawn_at = None
        if last is not None:
            (work / "last_screenshot.png").write_bytes(last)
        raise TimeoutError(
            f"the line was not drawn within {timeout:.0f} s ({attempts} screenshots; logs and "
            f"the last screenshot in {work})"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rrd", help="recording (.rrd)")
    parser.add_argument("png", help="screenshot to write (.png)")
    parser.add_argument("--width", type=int, default=1600)
    parser.add_argument("--height", type=int, default=1000)
    parser.add_argument("--timeout", type=float, default=150.0, help="s, the whole run")
    parser.add_argument("--workdir", help="keep logs and the browser profile here")
    parser.add_argument(
        "--when",
        help="URL fragment time, e.g. sim_time@0.8s (not honoured "
        "by the 0.41 web viewer for a served file, as far as tried)",
    )
    parser.add_argument(
        "--time-fraction",
        type=float,
        help="click the time track at this fraction (0 start .. 1 end)",
    )
    args = parser.parse_args(argv)
    if args.workdir:
        Path(args.workdir).mkdir(parents=True, exist_ok=True)
    shot = screenshot_rrd(
        args.rrd,
        args.width,
        args.height,
        args.timeout,
        workdir=args.workdir,
        when=args.when,
        time_fraction=args.time_fraction,
    )
    Path(args.png).parent.mkdir(parents=True, exist_ok=True)
    Path(args.png).write_bytes(shot.png)
    c = shot.check
    print(
        f"{args.png}: line drawn after {shot.seconds:.1f} s ({shot.attempts} screenshots), "
        f"{c.pixels} tension-coloured pixels over {100 * c.width_fraction:.0f}% of the view"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
