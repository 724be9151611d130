"""The identification job kind: Section 3.4.1's push and (3.53) fit as campaign jobs, under record noise."""

from pathlib import Path

import numpy as np
import pytest

from coop_pin.analysis import fit_second_order, push_disturbance
from coop_pin.cli import main
from coop_pin.control.loop import ForceTorqueSensor
from coop_pin.control.task_run import LoopSettings
from coop_pin.dynamics.system import load_scenario
from coop_pin.experiments.arm_push import push_arms
from coop_pin.experiments.campaigns import job_params, read_results, read_spec, run_campaign
from coop_pin.model.errors import ScenarioError

SCENARIO = Path(__file__).resolve().parents[1] / "robots" / "dual_panda_beam.toml"
NOMINAL = np.array([21.75, 360.0, 600.0])   # Theorem 5 for the beam (tests/test_analysis_arm_push.py)
SPEC = f"""
[campaign]
kind = "identification"
seed = 5
draws = 1
[identification]
scenario = "{SCENARIO}"
rate = 2000.0
duration = 1.0
[grid]
wrench_noise_force = [0.0, 2.0]   # N, handle F/T noise on the record
"""


def test_identification_campaign_fits_the_push_and_scatters_under_noise(tmp_path, capsys):
    (tmp_path / "id.toml").write_text(SPEC)
    spec = read_spec(tmp_path / "id.toml")
    run_campaign(spec, tmp_path / "id.zarr", workers=0)
    r = read_results(tmp_path / "id.zarr")
    got = np.column_stack([r[f"results/{q}"] for q in ("mass", "damping", "stiffness")])   # (2 jobs, 3)
    p = job_params(spec, 0)                         # job 0 by hand: the documented draws, the analysis API
    rng = np.random.default_rng(p["rng_seed"])
    W = push_disturbance(1.0, 1 / 2000.0, 10.0, 1.0, seed=int(rng.integers(2**31)), axes=[0])
    sensor = ForceTorqueSensor(noise_std=np.zeros(6), seed=int(rng.integers(2**31)))
    rec = push_arms(load_scenario(SCENARIO), W, 2000.0, LoopSettings(kp=1e5), sensor=sensor)
    fit = fit_second_order(rec.t, rec.wrench[:, 0], rec.pose_error[:, 0])
    assert got[0] == pytest.approx([fit.mass, fit.damping, fit.stiffness], rel=1e-12)
    assert np.abs(got[0] / NOMINAL - 1).max() < 0.1, got[0]      # the noise-free push: near Theorem 5
    assert not np.allclose(got[1], got[0], rtol=1e-3), "the record noise moves the fit"
    assert main(["campaign", "report", str(tmp_path / "id.zarr"), "--plots", str(tmp_path / "plots")]) == 0
    table = capsys.readouterr().out.splitlines()
    assert len(table) == 2 + 2 + 1 and "m* median" in table[1] and table[2].split()[1] == "1/1"
    assert (tmp_path / "plots" / "histograms.png").stat().st_size > 0


def test_an_identification_spec_refuses_closed_loop_parameters(tmp_path):
    (tmp_path / "bad.toml").write_text(SPEC.replace("wrench_noise_force", "payload_mass"))
    with pytest.raises(ScenarioError) as err:
        read_spec(tmp_path / "bad.toml")
    assert err.value.key == "grid.payload_mass"
    (tmp_path / "fit.toml").write_text(SPEC.replace('rate = 2000.0', 'fit = "coupled"'))
    with pytest.raises(ScenarioError) as err:
        read_spec(tmp_path / "fit.toml")
    assert err.value.key == "identification.fit"
