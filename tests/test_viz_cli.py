"""``coop-pin play``: HTML export and live playback from a saved trajectory file."""

from __future__ import annotations

import io
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import Trajectory, load_scenario
from coop_pin.cli import main
from coop_pin.viz import kinematic_trajectory

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
SCENARIO = ROBOTS / "dual_panda_beam.toml"


def trajectory_file(path, record, meta) -> Path:
    """A Trajectory file (the one format ``coop-pin play`` reads) of a kinematic record: the
    dynamic arrays are zero."""
    T, N, n = record.q.shape
    zeros = {"object_twist": np.zeros((T, 6)), "wrenches": np.zeros((T, N, 6)), "residual": np.zeros(T),
             "velocity_residual": np.zeros(T), "object_wrench": np.zeros((T, 6)), "v": np.zeros((T, N, n))}
    return Trajectory(t=record.t, q=record.q, object_pose=record.object_pose, meta=meta, **zeros).save(path)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    system = load_scenario(SCENARIO)
    poses = [system.object_pose0 * pin.SE3(np.eye(3), np.array([0.0, 0.0, z])) for z in (0.0, 0.02, 0.04)]
    traj = kinematic_trajectory(system, poses, dt=0.05)
    path = tmp_path_factory.mktemp("play") / "lift.npz"
    return trajectory_file(path, traj, {"system": system.name, "scenario": str(SCENARIO)})


def test_play_html_writes_one_frame_per_sample(saved, tmp_path, capsys):
    out = tmp_path / "lift.html"
    assert main(["play", str(saved), "--html", str(out), "--speed", "2"]) == 0
    assert out.is_file() and f"wrote {out}: 3 frames, 0.05 s playback" in capsys.readouterr().out


def test_play_live_plays_on_enter_and_stops_on_end_of_input(saved, monkeypatch, capsys):
    monkeypatch.setattr("sys.stdin", io.StringIO("\n"))
    assert main(["play", str(saved), "--live", "--speed", "10"]) == 0
    out = capsys.readouterr().out
    assert "meshcat: open http://127.0.0.1:" in out
    assert re.search(r"played [23] frames; meshcat server stopped", out), out


def test_play_without_a_known_scenario_says_what_to_pass(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    record = SimpleNamespace(t=np.zeros(1), q=np.zeros((1, 2, 7)), object_pose=np.zeros((1, 7)))
    path = trajectory_file(tmp_path / "x.npz", record, {"system": "nowhere"})
    assert main(["play", str(path), "--html", "x.html"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coop-pin play: error: --scenario") and err.count("\n") == 1, err
    assert str(path) in err, "it names the trajectory file that embeds no scenario"


def test_play_works_anywhere_from_the_scenario_the_file_embeds(tmp_path, monkeypatch, capsys):
    """A real Trajectory.save file of a scenario that no longer exists plays from an empty folder,
    with a progress bar on a terminal."""
    import sys

    from coop_pin.sim.simulator import simulate

    copy = tmp_path / "gone.toml"
    copy.write_text(SCENARIO.read_text())
    system = load_scenario(copy)
    copy.unlink()
    zero = [np.zeros(arm.nv) for arm in system.arms]
    traj = simulate(system, system.q0, zero, lambda t, q, v: zero, duration=0.004, dt=0.002)
    saved = traj.save(tmp_path / "sim.npz")
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.chdir(empty)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    out = tmp_path / "sim.html"
    assert main(["play", str(saved), "--html", str(out)]) == 0, capsys.readouterr().err
    captured = capsys.readouterr()
    assert f"wrote {out}: 3 frames" in captured.out
    assert "html: 100%" in captured.err and "3/3" in captured.err, f"no progress bar: {captured.err!r}"


def test_play_names_a_file_that_is_not_a_trajectory(tmp_path, capsys):
    path = tmp_path / "x.npz"
    np.savez(path, t=np.zeros(1), q=np.zeros((1, 2, 7)), object_pose=np.zeros((1, 7)))
    assert main(["play", str(path), "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "missing arrays" in err, err
