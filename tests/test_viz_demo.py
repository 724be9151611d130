"""``coop-pin demo``: the main job runs, reports honest numbers and writes both files."""

from __future__ import annotations

import base64
import contextlib
import io
import re
from pathlib import Path

import numpy as np
import pytest
import umsgpack

from coop_pin.cli import main
from coop_pin.control.tasks import make_task
from coop_pin.dynamics.system import load_scenario
from coop_pin.sim.simulator import Trajectory

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    patch = pytest.MonkeyPatch()
    patch.chdir(ROOT)  # the default scenario path is relative, as in README's first command
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["demo", "--duration", "0.3", "--record-every", "20", "--out-dir", str(out)])
    patch.undo()
    return rc, buf.getvalue(), out


def test_demo_writes_trajectory_and_playback(demo):
    rc, text, out = demo
    assert rc == 0, text
    traj = Trajectory.load(out / "demo.npz")
    assert traj.meta["scenario"].endswith("dual_panda_beam.toml") and traj.meta["task"] == "lift"
    assert len(traj.t) == 16 and traj.t[-1] == pytest.approx(0.3)
    assert f"demo.html ({len(traj.t)} frames" in text
    html = (out / "demo.html").read_text(encoding="utf-8")
    blobs = re.findall(r'"data:application/octet-binary;base64,([^"]+)"', html)
    animation = umsgpack.unpackb(base64.b64decode(blobs[-1]))
    assert animation["type"] == "set_animation"
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    for path in ("/meshcat/coop_pin/object", "/meshcat/coop_pin/setpoints/desired",
                 "/meshcat/coop_pin/wrenches/arm1/internal"):
        assert len(clips[path]["tracks"][0]["keys"]) == len(traj.t), path


def test_demo_summary_matches_the_saved_trajectory(demo):
    """The printed peak tracking error, recomputed from demo.npz and the task's own setpoints."""
    rc, text, out = demo
    traj = Trajectory.load(out / "demo.npz")
    system = load_scenario(ROOT / "robots" / "dual_panda_beam.toml")
    task = make_task("lift", system.object_pose0)
    errors = [np.linalg.norm(p[:3] - task(t).pose.translation) for t, p in zip(traj.t, traj.object_pose)]
    printed = float(re.search(r"object position error\s+peak ([0-9.e+-]+) m", text).group(1))
    assert printed == pytest.approx(max(errors), rel=1e-2, abs=1e-9)
    residual = float(re.search(r"max grasp residual\s+([0-9.e+-]+)", text).group(1))
    assert residual == pytest.approx(traj.residual.max(), rel=1e-2)
    for label in ("peak internal wrench", "real-time factor"):
        assert label in text


def test_demo_rejects_bad_options_before_simulating(tmp_path, capsys):
    assert main(["demo", "--record-every", "0", "--out-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coop-pin demo: error: --record-every = 0") and err.count("\n") == 1, err
    assert main(["demo", "--out-dir", str(tmp_path / "missing")]) == 2
    assert f"--out-dir = '{tmp_path / 'missing'}'" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
