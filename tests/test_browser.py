"""An exported HTML playback opened in a real browser (headless Chromium, software GL).

Checks what a user sees: the page renders both arms and the object (the screenshot differs
from the same page with an empty scene, and robot-white pixels appear on both sides), and
the browser's own meshcat animator holds one keyframe per recorded sample and, sought to its
end, puts every animated node on its last keyframe.

One Chromium process is driven over the DevTools protocol (``--remote-debugging-pipe``): the
test waits for the page's own "scene loaded" flag instead of guessing a time budget, and
every wait has a deadline. Skipped only when Chromium is missing outside CI; with
``CI=true`` a missing Chromium is a failure (``.ci/run`` installs Debian's ``chromium``).
"""

from __future__ import annotations

import base64
import io
import json
import os
import select
import shutil
import signal
import subprocess
import time
from pathlib import Path

import meshcat
import numpy as np
import pinocchio as pin
import pytest

from coop_pin import load_scenario
from coop_pin.viz import OfflineWindow, export_html, kinematic_trajectory
from coop_pin.viz import playback as pb

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
SIZE = (640, 480)
STEP_TIMEOUT_S = 180   # one page load takes 5-20 s; the margin is for a heavily shared machine
CHANGED = 40           # a pixel "changed" when a channel differs by more than this (0-255)
MIN_CHANGED = 0.03     # fraction of changed pixels scene vs. empty scene
WHITE_MIN = 0.004      # fraction of robot-white pixels required in each image half
CONTROLS_BAR = 24      # px: meshcat's "Open Controls" bar (white text) is cut off before analysis
LOADED = """new Promise(function (done) {
  if (window.meshcatSceneLoaded) { done(true); return; }
  window.addEventListener("meshcat-scene-loaded", function () { done(true); });
}).then(function () { return new Promise(function (done) {
  requestAnimationFrame(function () { requestAnimationFrame(function () { done(true); }); });
}); })"""
PROBE = """(function () {
  var a = viewer.animator, keys = [], detached = 0, err = 0;
  a.seek(a.duration);  // the end state, whatever the headless clock did
  a.actions.forEach(function (action) {
    var root = action.getRoot();
    if (!root.parent) { detached += 1; }
    action.getClip().tracks.forEach(function (t) {
      keys.push(t.times.length);
      if (t.name === ".position") {
        for (var j = 0; j < 3; j++) {
          err = Math.max(err, Math.abs(root.position.getComponent(j) - t.values[t.values.length - 3 + j]));
        }
      }
    });
  });
  return {actions: a.actions.length, keys: Array.from(new Set(keys)), duration: a.duration,
          detached: detached, end_error: err};
})()"""


class Browser:
    """Headless Chromium on one page, driven over the DevTools protocol on a pipe (fds 3, 4)."""

    def __init__(self, exe: str, profile: Path):
        cmd_r, self._cmd_w = os.pipe()
        self._out_r, out_w = os.pipe()

        def child_fds():
            os.dup2(cmd_r, 3)
            os.dup2(out_w, 4)

        self.proc = subprocess.Popen(
            [exe, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--hide-scrollbars", "--mute-audio", "--no-first-run", "--remote-debugging-pipe",
             f"--user-data-dir={profile}", f"--window-size={SIZE[0]},{SIZE[1]}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=child_fds, pass_fds=(3, 4),
            start_new_session=True)
        os.close(cmd_r)
        os.close(out_w)
        self._buffer, self._id = b"", 0
        page = next(t for t in self.call("Target.getTargets")["targetInfos"] if t["type"] == "page")
        self._session = self.call("Target.attachToTarget", targetId=page["targetId"], flatten=True)["sessionId"]
        self.call("Page.enable", session=True)
        self.call("Emulation.setDeviceMetricsOverride", session=True, width=SIZE[0], height=SIZE[1],
                  deviceScaleFactor=1, mobile=False)

    def call(self, method: str, session: bool = False, **params) -> dict:
        """Send one command and return its result (events in between are skipped)."""
        self._id += 1
        message = {"id": self._id, "method": method, "params": params}
        if session:
            message["sessionId"] = self._session
        os.write(self._cmd_w, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + STEP_TIMEOUT_S
        while True:
            reply = json.loads(self._read_message(deadline))
            if reply.get("id") == self._id:
                assert "error" not in reply, f"{method}: {reply['error']}"
                return reply["result"]

    def _read_message(self, deadline: float) -> bytes:
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._out_r], [], [], left)[0]:
                pytest.fail(f"chromium did not answer within {STEP_TIMEOUT_S} s")
            chunk = os.read(self._out_r, 1 << 20)
            assert chunk, "chromium closed its DevTools pipe"
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return message

    def evaluate(self, expression: str):
        result = self.call("Runtime.evaluate", session=True, expression=expression, awaitPromise=True,
                           returnByValue=True)
        assert "exceptionDetails" not in result, result["exceptionDetails"]
        return result["result"].get("value")

    def open(self, page: Path) -> None:
        """Navigate to ``page`` and wait until its meshcat scene is loaded and drawn twice."""
        self.call("Page.navigate", session=True, url=page.as_uri())
        assert self.evaluate(LOADED) is True

    def screenshot(self) -> np.ndarray:
        from PIL import Image

        png = base64.b64decode(self.call("Page.captureScreenshot", session=True, format="png")["data"])
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)[CONTROLS_BAR:]

    def close(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait()
        os.close(self._cmd_w)
        os.close(self._out_r)


@pytest.fixture(scope="module")
def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("CI=true but chromium is not installed: .ci/run must apt-get install -y chromium")
        pytest.skip("chromium is not installed (apt-get install -y chromium); with CI=true this test fails")
    return exe


@pytest.fixture(scope="module")
def seen(chromium, tmp_path_factory):
    """Export a dual-Panda lift (5 samples) and an empty scene with the same camera; look at both."""
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    poses = [system.object_pose0 * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1 * s])) for s in np.linspace(0, 1, 5)]
    traj = kinematic_trajectory(system, poses, dt=0.1)
    tmp = tmp_path_factory.mktemp("browser")
    scene = export_html(system, traj, tmp / "scene.html", speed=1.0)
    window = OfflineWindow()
    pb._aim_camera(meshcat.Visualizer(window=window), system)  # same camera, nothing in the scene
    empty = tmp / "empty.html"
    empty.write_text(window.get_scene(), encoding="utf-8")
    browser = Browser(chromium, tmp / "profile")
    try:
        browser.open(scene.path)
        shot = browser.screenshot()
        probe = browser.evaluate(PROBE)
        browser.open(empty)
        blank = browser.screenshot()
    finally:
        browser.close()
    return {"shot": shot, "blank": blank, "probe": probe, "traj": traj}


def white_fraction(img: np.ndarray) -> float:
    """Share of light grey pixels (the Panda's links); meshcat's background is a blue gradient."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return float(np.mean((np.minimum(r, g) > 170) & (np.abs(r - b) < 30) & (np.abs(r - g) < 30)))


def test_browser_shows_both_arms_and_the_object(seen):
    shot, blank = seen["shot"], seen["blank"]
    assert shot.shape == blank.shape == (SIZE[1] - CONTROLS_BAR, SIZE[0], 3)
    changed = float(np.mean(np.abs(shot - blank).max(axis=2) > CHANGED))
    assert changed > MIN_CHANGED, f"only {changed:.1%} of pixels differ from an empty scene: nothing rendered?"
    half = SIZE[0] // 2
    for name, part in (("left", shot[:, :half]), ("right", shot[:, half:])):
        assert white_fraction(part) > WHITE_MIN, f"no robot-white pixels in the {name} half: an arm is missing"
    assert white_fraction(blank) < WHITE_MIN / 10, "the empty scene should have no robot-white pixels"


def test_browser_animation_has_one_keyframe_per_sample(seen):
    probe, traj = seen["probe"], seen["traj"]
    assert probe["keys"] == [len(traj.t)], f"keyframes per track {probe['keys']}, expected {len(traj.t)}"
    assert probe["actions"] >= 2 * 11 + 1, "every arm mesh and the object must be animated"
    assert probe["duration"] == pytest.approx(traj.t[-1] - traj.t[0])
    assert probe["detached"] == 0, f"{probe['detached']} animations drive objects no longer in the scene"
    assert probe["end_error"] < 1e-5, f"a node ended {probe['end_error']:.2e} m from its last keyframe"
