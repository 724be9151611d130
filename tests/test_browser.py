"""An exported HTML playback opened in a real browser (headless Chromium, software GL).

Checks what a user sees: the page renders both arms and the object (the screenshot differs
from the same page with an empty scene, and robot-white pixels appear on both sides), and
the browser's own meshcat animator holds one keyframe per recorded sample and, sought to its
end, puts every animated node on its last keyframe. Skipped only when
Chromium is missing outside CI; with ``CI=true`` a missing Chromium is a failure (``.ci/run``
installs Debian's ``chromium``).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import load_scenario
from coop_pin.viz import OfflineWindow, export_html, kinematic_trajectory
from coop_pin.viz import playback as pb

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
SIZE = (640, 480)
CHROMIUM_TIMEOUT_S = 240  # a run takes 5-20 s; the margin is for a heavily shared machine
CHANGED = 40           # a pixel "changed" when a channel differs by more than this (0-255)
MIN_CHANGED = 0.03     # fraction of changed pixels scene vs. empty scene
WHITE_MIN = 0.004      # fraction of robot-white pixels required in each image half
CONTROLS_BAR = 24      # px: meshcat's "Open Controls" bar (white text) is cut off before analysis
PROBE = """<script>
window.addEventListener("meshcat-scene-loaded", function () { setTimeout(function () {
  var a = viewer.animator, keys = [], detached = 0, err = 0;
  a.seek(a.duration);  // the end state, whether or not headless frames advanced the clock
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
  document.title = "probe:" + JSON.stringify({actions: a.actions.length, keys: Array.from(new Set(keys)),
                                              duration: a.duration, detached: detached, end_error: err});
}, 500); });
</script>
"""


@pytest.fixture(scope="module")
def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("CI=true but chromium is not installed: .ci/run must apt-get install -y chromium")
        pytest.skip("chromium is not installed (apt-get install -y chromium); with CI=true this test fails")
    return exe


def run_chromium(exe: str, page: Path, *args: str) -> str:
    """Run headless Chromium on ``page`` with a fresh profile; kill its process group on timeout.

    A profile of its own per run: a second Chromium on a profile still locked by the first
    hands its work to that instance instead of running. Returns stdout.
    """
    profile = page.parent / f"profile-{page.stem}-{len(list(page.parent.glob('profile-*')))}"
    cmd = [exe, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
           "--hide-scrollbars", "--mute-audio", "--no-first-run", f"--user-data-dir={profile}",
           f"--window-size={SIZE[0]},{SIZE[1]}", "--virtual-time-budget=5000", *args, page.as_uri()]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=CHROMIUM_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"chromium did not finish {page.name} within {CHROMIUM_TIMEOUT_S} s")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, f"chromium failed ({proc.returncode}): {err.decode(errors='replace')[-2000:]}"
    return out.decode("utf-8", "replace")


def screenshot(exe: str, page: Path) -> np.ndarray:
    from PIL import Image

    png = page.with_suffix(".png")
    run_chromium(exe, page, f"--screenshot={png}")
    return np.asarray(Image.open(png).convert("RGB"), dtype=int)[CONTROLS_BAR:]


def white_fraction(img: np.ndarray) -> float:
    """Share of light grey pixels (the Panda's links); meshcat's background is a blue gradient."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return float(np.mean((np.minimum(r, g) > 170) & (np.abs(r - b) < 30) & (np.abs(r - g) < 30)))


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """The exported dual-Panda lift (5 samples) and the same page with an empty scene."""
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    poses = [system.object_pose0 * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1 * s])) for s in np.linspace(0, 1, 5)]
    traj = kinematic_trajectory(system, poses, dt=0.1)
    tmp = tmp_path_factory.mktemp("browser")
    scene = export_html(system, traj, tmp / "scene.html", speed=1.0)
    window = OfflineWindow()
    import meshcat

    pb._aim_camera(meshcat.Visualizer(window=window), system)  # same camera, nothing in the scene
    empty = tmp / "empty.html"
    empty.write_text(window.get_scene(), encoding="utf-8")
    return tmp, scene, empty, traj


def test_browser_shows_both_arms_and_the_object(chromium, pages):
    tmp, scene, empty, _ = pages
    shot, blank = screenshot(chromium, scene.path), screenshot(chromium, empty)
    assert shot.shape == blank.shape == (SIZE[1] - CONTROLS_BAR, SIZE[0], 3)
    changed = float(np.mean(np.abs(shot - blank).max(axis=2) > CHANGED))
    assert changed > MIN_CHANGED, f"only {changed:.1%} of pixels differ from an empty scene: nothing rendered?"
    half = SIZE[0] // 2
    for name, part in (("left", shot[:, :half]), ("right", shot[:, half:])):
        assert white_fraction(part) > WHITE_MIN, f"no robot-white pixels in the {name} half: an arm is missing"
    assert white_fraction(blank) < WHITE_MIN / 10, "the empty scene should have no robot-white pixels"


def test_browser_animation_has_one_keyframe_per_sample(chromium, pages):
    tmp, scene, _, traj = pages
    probed = tmp / "probed.html"
    probed.write_text(scene.path.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"), encoding="utf-8")
    dom = run_chromium(chromium, probed, "--dump-dom")
    found = re.search(r"<title>probe:(.*?)</title>", dom)
    assert found, "the probe never ran: the page did not load its scene"
    probe = json.loads(found.group(1).replace("&quot;", '"'))
    assert probe["keys"] == [len(traj.t)], f"keyframes per track {probe['keys']}, expected {len(traj.t)}"
    assert probe["actions"] >= 2 * 11 + 1, "every arm mesh and the object must be animated"
    assert probe["duration"] == pytest.approx(traj.t[-1] - traj.t[0])
    assert probe["detached"] == 0, f"{probe['detached']} animations drive objects no longer in the scene"
    assert probe["end_error"] < 1e-5, f"a node ended {probe['end_error']:.2e} m from its last keyframe"
