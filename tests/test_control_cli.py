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
    for phrase in ("object position error", "peak internal wrench", "constraint residual", "real-time factor"):
        assert phrase in captured.out, f"summary lacks {phrase!r}:\n{captured.out}"
    assert captured.err == "", "no progress bar when stderr is not a terminal"
    traj = Trajectory.load(out)
    assert traj.q.shape == (31, 2, 7) and traj.meta["task"] == "lift"
    assert np.all(np.isfinite(traj.wrenches))


@pytest.mark.parametrize("argv, message", [
    (["--task", "fly"], "unknown task 'fly'"),
    (["--rate", "0"], "rate = 0.0: expected"),
    (["--duration", "-1"], "duration = -1.0: expected"),
    (["--motion-time", "0"], "task duration T must be a finite number > 0 s"),
    (["--out", "/nonexistent-folder/t.npz"], "output folder"),
])
def test_simulate_rejects_bad_parameters(root, capsys, argv, message):
    assert main(["simulate", SCENARIO, "--duration", "0.2", *argv]) == 2
    assert message in capsys.readouterr().err


def test_simulate_rejects_unreachable_task(root, tmp_path, capsys, monkeypatch):
    import coop_pin.control.tasks as tasks

    monkeypatch.setitem(tasks.TASKS, "lift", dict(tasks.TASKS["lift"], delta=(0.0, 0.0, 1.5)))
    out = tmp_path / "t.npz"
    assert main(["simulate", SCENARIO, "--duration", "0.2", "--out", str(out)]) == 2
    assert "is not reachable" in capsys.readouterr().err and not out.exists()


def test_progress_bar_on_a_terminal(root, capsys, monkeypatch):
    import sys

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert main(["simulate", SCENARIO, "--task", "hold", "--duration", "0.05"]) == 0
    err = capsys.readouterr().err
    assert "100.0 %" in err and err.count("\r") >= 2, f"no progress bar on a terminal: {err!r}"
