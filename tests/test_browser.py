"""An exported HTML playback opened in a real browser (headless Chromium, software GL).

Checks what a user sees: the page renders the scene (the screenshot differs from the same
page with an empty scene); in the dual-Panda, dual-Baxter and three-arm scenes, each arm and
the object, shown alone (the page hides the other nodes), changes pixels of the bare sky, and
none at the image border (the camera frames the whole scene; judged from the
rendered pixels, not from the camera the code computed); the legend is on the page; and the
browser's own meshcat animator holds one keyframe per recorded sample and, sought to its end,
puts every animated node on its last keyframe.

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
from coop_pin.viz.framing import aim_camera

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
SIZE = (640, 480)
STEP_TIMEOUT_S = 180   # one page load takes 5-20 s; the margin is for a heavily shared machine
CHANGED = 40           # a pixel "changed" when a channel differs by more than this (0-255)
MIN_CHANGED = 0.03     # fraction of changed pixels scene vs. empty scene
MIN_PIXELS = 150       # changed pixels each arm and the object must cover
BORDER_PX = 2          # no changed pixel in this band along the image edges: nothing cut off
SCENES = ["dual_panda_beam", "dual_baxter_box", "tri_hetero_plate"]
LEGEND = """(function () {
  var legend = document.getElementById("coop-pin-legend");
  return legend ? legend.innerText : null;
})()"""
SHOW_ONLY = """(function (parts, shown) {
  var legend = document.getElementById("coop-pin-legend");
  if (legend) { legend.style.display = "none"; }
  viewer.set_property(["Axes"], "visible", false);
  viewer.set_property(["meshcat", "floor"], "visible", false);
  parts.forEach(function (p) { viewer.set_property(["meshcat", "coop_pin", p], "visible", p === shown); });
  viewer.set_dirty();
  return new Promise(function (done) {
    requestAnimationFrame(function () { requestAnimationFrame(function () { done(true); }); });
  });
})(%s, %s)"""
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




def isolate(browser: Browser, parts: list[str], shown: str | None) -> np.ndarray:
    """Screenshot with only node ``coop_pin/<shown>`` of ``parts`` visible (None: none), no grid, triad or legend."""
    browser.evaluate(SHOW_ONLY % (json.dumps(parts), json.dumps(shown)))
    return browser.screenshot()


@pytest.fixture(scope="module")
def shots(chromium, tmp_path_factory):
    """Each scene exported and shot whole, bare (sky only) and with one part at a time; an empty page too."""
    tmp = tmp_path_factory.mktemp("browser")
    browser = Browser(chromium, tmp / "profile")
    out = {}
    try:
        for name in SCENES:
            system = load_scenario(ROBOTS / f"{name}.toml")
            samples = 5 if name == "dual_panda_beam" else 2
            poses = [system.object_pose0 * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1 * s]))
                     for s in np.linspace(0, 1, samples)]
            traj = kinematic_trajectory(system, poses, dt=0.1)
            export = export_html(system, traj, tmp / f"{name}.html")
            browser.open(export.path)
            shot = browser.screenshot()
            probe, legend = browser.evaluate(PROBE), browser.evaluate(LEGEND)
            parts = [f"arm{i}" for i in range(system.N)] + ["object"]
            bare = isolate(browser, parts, None)
            alone = {part: isolate(browser, parts, part) for part in parts}
            out[name] = {"shot": shot, "bare": bare, "alone": alone, "probe": probe, "legend": legend,
                         "traj": traj, "view": export.view}
        window = OfflineWindow()
        aim_camera(meshcat.Visualizer(window=window), out["dual_panda_beam"]["view"])
        window.orbit_target = out["dual_panda_beam"]["view"].target
        empty = tmp / "empty.html"
        empty.write_text(window.get_scene(), encoding="utf-8")
        browser.open(empty)
        out["empty"] = browser.screenshot()
    finally:
        browser.close()
    if os.environ.get("COOP_PIN_SHOTS"):   # to look at them: COOP_PIN_SHOTS=/some/folder pytest tests/test_browser.py
        from PIL import Image
        for name in SCENES:
            Image.fromarray(out[name]["shot"].astype(np.uint8)).save(Path(os.environ["COOP_PIN_SHOTS"]) / f"{name}.png")
    return out


def changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mask of pixels where some channel differs by more than CHANGED."""
    return np.abs(a - b).max(axis=2) > CHANGED


def test_browser_renders_the_scene(shots):
    shot, blank = shots["dual_panda_beam"]["shot"], shots["empty"]
    assert shot.shape == blank.shape == (SIZE[1] - CONTROLS_BAR, SIZE[0], 3)
    share = float(np.mean(changed(shot, blank)))
    assert share > MIN_CHANGED, f"only {share:.1%} of pixels differ from an empty scene: nothing rendered?"


@pytest.mark.parametrize("name", SCENES)
def test_browser_frames_every_arm_and_the_object(shots, name):
    bare = shots[name]["bare"]
    border = np.ones(bare.shape[:2], dtype=bool)
    border[BORDER_PX:-BORDER_PX, BORDER_PX:-BORDER_PX] = False
    for part, img in shots[name]["alone"].items():
        mask = changed(img, bare)
        assert mask.sum() >= MIN_PIXELS, f"{name}: {part} covers {mask.sum()} pixels: not in view"
        assert not (mask & border).any(), f"{name}: {part} reaches the image border: cut off"


@pytest.mark.parametrize("name", SCENES)
def test_browser_page_has_a_legend(shots, name):
    legend = shots[name]["legend"]
    assert legend is not None and "object" in legend and name in legend, f"legend: {legend!r}"


def test_browser_animation_has_one_keyframe_per_sample(shots):
    probe, traj = shots["dual_panda_beam"]["probe"], shots["dual_panda_beam"]["traj"]
    assert probe["keys"] == [len(traj.t)], f"keyframes per track {probe['keys']}, expected {len(traj.t)}"
    assert probe["actions"] >= 2 * 11 + 1, "every arm mesh and the object must be animated"
    assert probe["duration"] == pytest.approx(traj.t[-1] - traj.t[0])
    assert probe["detached"] == 0, f"{probe['detached']} animations drive objects no longer in the scene"
    assert probe["end_error"] < 1e-5, f"a node ended {probe['end_error']:.2e} m from its last keyframe"
