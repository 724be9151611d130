"""``coop-pin simulate``: a short run end to end, and every bad parameter rejected before simulating."""

import numpy as np
import pytest

from coop_pin.cli import main
from coop_pin.sim.simulator import Trajectory

SCENARIO = "robots/dual_panda_beam.toml"


@pytest.fixture
def root(monkeypatch):
    from pathlib import Path

    monkeypatch.chdir(Path(__file__).resolve().parents[1])


def test_simulate_writes_trajectory_and_summary(root, tmp_path, capsys):
    out = tmp_path / "traj.npz"
    rc = main(["simulate", SCENARIO, "--task", "lift", "--duration", "0.3", "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    for phrase in ("object position error", "peak internal wrench", "grasp residual", "real-time factor"):
        assert phrase in captured.out, f"summary lacks {phrase!r}:\n{captured.out}"
    assert captured.err == "", "no progress bar when stderr is not a terminal"
    traj = Trajectory.load(out)
    assert traj.q.shape == (31, 2, 7) and traj.meta["task"] == "lift"
    assert np.all(np.isfinite(traj.wrenches))


def test_simulate_adapt_reports_the_estimates(root, tmp_path, capsys):
    out = tmp_path / "adapt.npz"
    rc = main(["simulate", SCENARIO, "--task", "wobble", "--duration", "0.3", "--grasp-bias", "0.3", "0.03",
               "--adapt", "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "grasp estimates adapted online" in captured.out and "final errors 3.000e-01 rad" in captured.out, \
        "0.3 s is less than one PE window: no update yet, the bias is reported as is"
    assert Trajectory.load(out).meta["grasp_bias"] == [0.3, 0.03]


@pytest.mark.parametrize("argv, named", [
    (["--task", "fly"], "'fly'"),
    (["--rate", "0"], "rate"),
    (["--duration", "-1"], "duration"),
    (["--motion-time", "0"], "T = 0.0"),
    (["--out", "/nonexistent-folder/t.npz"], "--out = '/nonexistent-folder/t.npz'"),
    (["--record-every", "0"], "--record-every = 0"),
    (["--adapt", "--squeeze", "5"], "--squeeze = 5.0"),
])
def test_simulate_rejects_bad_parameters_in_one_line(root, capsys, argv, named):
    """One line on stderr that names the offending setting, exit code 2, before any simulation."""
    assert main(["simulate", SCENARIO, "--duration", "0.2", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coop-pin simulate: error: ") and err.count("\n") == 1, err
    assert named in err, err


def test_simulate_rejects_unreachable_task(root, tmp_path, capsys, monkeypatch):
    import coop_pin.control.tasks as tasks

    monkeypatch.setitem(tasks.TASKS, "lift", dict(tasks.TASKS["lift"], delta=(0.0, 0.0, 1.5)))
    out = tmp_path / "t.npz"
    assert main(["simulate", SCENARIO, "--duration", "0.2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coop-pin simulate: error: task 'lift'") and err.count("\n") == 1, err
    assert not out.exists()


def test_progress_bar_on_a_terminal(root, capsys, monkeypatch):
    import sys

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert main(["simulate", SCENARIO, "--task", "hold", "--duration", "0.05"]) == 0
    err = capsys.readouterr().err
    assert "100%" in err and "s simulated" in err and err.count("\r") >= 2, f"no progress bar on a terminal: {err!r}"
