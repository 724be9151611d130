"""The shipped scenarios of the arms example-robot-data 6 adds (Talos, PR2, Unitree Z1, and a four-arm
plate of 8-, 7- and 6-joint arms), each as a user meets it: ``coop-pin inspect``, a short
``coop-pin simulate`` whose trajectory file reloads, and ``coop-pin export-mjcf``, whose file MuJoCo
compiles with one weld per arm. The dynamics of these scenarios are checked with every other
shipped one (tests/test_compiled.py: Gauss kernel = reference; tests/test_interop_mujoco.py:
the export reproduces M, bias and EE poses)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from coop_pin import Trajectory, load_scenario
from coop_pin.cli import main

NEW_SCENARIOS = {   # name -> (registry names of the arms, a task it can run)
    "talos_box": (["talos_left", "talos_right"], "lift"),
    "pr2_tray": (["pr2_left", "pr2_right"], "lift"),
    "dual_z1_beam": (["z1", "z1"], "lift"),
    "quad_mixed_plate": (["panda", "ur5", "z1", "pr2_left_torso"], "rotate"),
}
CLOSURE_TOL = 1e-9      # m, rad: IK closes the chain at load
RESIDUAL_TOL = 1e-5     # m, rad: the grasp residual a 0.1 s run may reach
MIN_SIGMA = 0.05        # sigma_min(J) at the closed configuration: away from singularities


@pytest.mark.parametrize("name", sorted(NEW_SCENARIOS))
def test_new_scenario_inspects_simulates_and_exports(name, tmp_path, capsys):
    arms, task = NEW_SCENARIOS[name]
    system = load_scenario(name)
    assert system.robots == arms
    assert main(["inspect", name]) == 0
    out = capsys.readouterr().out
    sigmas = [float(s) for s in re.findall(r"sigma_min\(J\) (\S+)", out)]
    assert len(sigmas) == len(arms) and min(sigmas) >= MIN_SIGMA, out
    assert float(re.search(r"max closure residual (\S+)", out).group(1)) <= CLOSURE_TOL, out

    traj = tmp_path / "run.npz"
    assert main(["simulate", name, "--task", task, "--duration", "0.1", "--out", str(traj)]) == 0
    out = capsys.readouterr().out
    assert float(re.search(r"max grasp residual\s+(\S+)", out).group(1)) <= RESIDUAL_TOL, out
    run = Trajectory.load(traj)
    assert run.meta["robots"] == arms and np.all(np.isfinite(run.q))

    mujoco = pytest.importorskip("mujoco")
    assert main(["export-mjcf", name, str(tmp_path / "model.xml"), "--no-visuals"]) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "model.xml"))
    assert model.neq == len(arms) and model.nv == sum(a.nv for a in system.arms) + 6
