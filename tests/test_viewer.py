"""The live viewer of render_mode="human" (crane_env.envs.viewer): a viser web page, checked by
HTTP and, in headless Chromium, by a screenshot that shows the crane. The servers listen on
127.0.0.1 at a port the OS picks; every wait is bounded and every server is stopped."""

import base64
import io
import json
import os
import re
import shutil
import subprocess
import threading
import time
import urllib.error
import urllib.request

import gymnasium as gym
import numpy as np
import pytest

import crane_env  # noqa: F401 - registers the envs
from crane_env.physics import Simulator

viser = pytest.importorskip("viser", reason='the viewer extra is not installed (pip install -e ".[viewer]")')

from crane_env.envs.viewer import CraneViewer, _wxyz  # noqa: E402


def _get(url: str, timeout: float = 10.0) -> str:
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return r.read().decode("utf-8", "replace")


def test_quaternions_of_rotations():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        w, x, y, z = q
        R = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
        p = _wxyz(R)
        assert min(np.abs(p - q).max(), np.abs(p + q).max()) < 1e-9


def test_viewer_serves_the_page_and_the_scene():
    sim = Simulator()
    sim.reset(swing=0.5, elevation=0.8, telescope=12.0, rope=4.0, payload=1000.0)
    v = CraneViewer(host="127.0.0.1", port=0, verbose=False)
    try:
        assert v.port > 0 and v.url == f"http://127.0.0.1:{v.port}"
        assert v.render(sim) is None and v.frames == 1
        for name in ("/crane/carrier", "/crane/boom_base", "/crane/boom_inner", "/crane/load", "/crane/rope"):
            assert name in v._handles
        box = v._handles["/crane/boom_base"][0]
        assert np.allclose(box.position, next(s.center for s in v._builder.build(sim).solids if s.name == "boom_base"))
        assert "<html" in _get(v.url).lower()
    finally:
        v.close()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:  # the server goes away
        try:
            _get(v.url, timeout=1.0)
        except (urllib.error.URLError, ConnectionError, OSError):
            break
        time.sleep(0.2)
    else:
        pytest.fail("the viewer's server still answers after close()")


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class Chromium:
    """Headless Chromium (software WebGL) driven over the DevTools protocol: real-time, bounded
    waits (no virtual time, which a page on a live websocket may never let settle)."""

    def __init__(self, profile: str, size=(1000, 700), timeout: float = 60.0):
        cmd = [
            _chromium(),
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            "--hide-scrollbars",
            "--remote-debugging-address=127.0.0.1",
            "--remote-debugging-port=0",
            f"--user-data-dir={profile}",
            f"--window-size={size[0]},{size[1]}",
            "about:blank",
        ]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self._id = 0
        self.ws = None
        try:
            port = self._devtools_port(timeout)
            deadline = time.monotonic() + timeout
            while True:
                pages = [t for t in json.loads(_get(f"http://127.0.0.1:{port}/json/list")) if t.get("type") == "page"]
                if pages or time.monotonic() > deadline:
                    break
                time.sleep(0.2)
            from websockets.sync.client import connect

            self.ws = connect(pages[0]["webSocketDebuggerUrl"], max_size=64 * 1024 * 1024, open_timeout=timeout)
            self.call(
                "Emulation.setDeviceMetricsOverride", width=size[0], height=size[1], deviceScaleFactor=1, mobile=False
            )
        except BaseException:
            self.close()
            raise

    def _devtools_port(self, timeout: float) -> int:
        found: list = []

        def read():
            for line in self.proc.stderr:
                m = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
                if m:
                    found.append(int(m.group(1)))
                    return

        t = threading.Thread(target=read, daemon=True)
        t.start()
        t.join(timeout)
        if not found:
            raise RuntimeError("Chromium did not open its DevTools port")
        return found[0]

    def call(self, method: str, timeout: float = 30.0, **params) -> dict:
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            msg = json.loads(self.ws.recv(timeout=max(0.1, deadline - time.monotonic())))
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def screenshot(self) -> np.ndarray:
        from PIL import Image

        # the first one waits for the page's first frame (software WebGL: tens of seconds on a busy machine)
        data = base64.b64decode(self.call("Page.captureScreenshot", timeout=120.0, format="png")["data"])
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)

    def close(self) -> None:
        if self.ws is not None:
            self.ws.close()
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=10)


def _crane_pixels(img: np.ndarray) -> tuple[int, int]:
    """(yellow machine, red failure outline) pixel counts of a screenshot's 3D view, clear of
    the page's own widgets (a notice top left, the panel top right, the axes bottom left)."""
    view = img[200:640, 80:]
    red, green, blue = view[..., 0], view[..., 1], view[..., 2]
    crane = (red > 150) & (green > 110) & (blue < 100) & (red - blue > 90)
    failed = (red > 150) & (green < 70) & (blue < 70)
    return int(crane.sum()), int(failed.sum())


@pytest.mark.slow
@pytest.mark.skipif(_chromium() is None, reason="no Chromium on this machine (apt-get install -y chromium)")
def test_human_mode_page_in_headless_chromium_shows_the_crane(tmp_path, monkeypatch):
    monkeypatch.setenv("CRANE_VIEWER_PORT", "0")
    env = gym.make("CraneRecover-v0", render_mode="human")
    try:
        env.reset(seed=0)  # the ground under outrigger d fails at 7.5 s
        assert env.render() is None
        viewer = env.unwrapped._renderer
        assert isinstance(viewer, CraneViewer) and viewer.host == "127.0.0.1"
        for _ in range(85):
            _, _, term, _, _ = env.step(np.zeros(env.action_space.shape, np.float32))
            if term:
                break
        env.render()
        frames = viewer.frames
        deadline = time.monotonic() + 60.0  # a hang guard, not a speed bound
        while viewer.frames == frames and time.monotonic() < deadline:
            time.sleep(0.1)
        assert viewer.frames > frames  # the viewer follows the env on its own too
        browser = Chromium(str(tmp_path / "chromium-profile"))
        try:
            browser.call("Page.navigate", url=viewer.url)
            deadline = time.monotonic() + 150.0
            while True:  # until the page shows the crane, or the deadline
                time.sleep(1.0)
                crane, failed = _crane_pixels(browser.screenshot())
                if (crane > 2000 and failed > 20) or time.monotonic() > deadline:
                    break
            time.sleep(1.0)
            img = browser.screenshot()
        finally:
            browser.close()
    finally:
        env.close()
    from PIL import Image

    shot = tmp_path / "viewer.png"
    Image.fromarray(img.astype(np.uint8)).save(shot)
    assert img.shape == (700, 1000, 3)
    assert img.std() > 15  # not blank
    crane, failed = _crane_pixels(img)
    assert crane > 2000, crane  # the yellow machine
    assert failed > 20, failed  # the failed patch's red outline
    out = os.environ.get("CRANE_VIEWER_SCREENSHOT")
    if out:  # keep the picture (e.g. for the docs)
        shutil.copy(shot, out)
