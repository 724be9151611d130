"""The chunked on-disk sweep: resume after interruption, refusal of a foreign directory, CLI."""

import json

import pytest

from coop_pin.cli import main
from coop_pin.model.arm import Arm
from coop_pin.model.errors import FileFormatError
from coop_pin.robust import nominal_estimate
from coop_pin.robust.bounds import UncertainSet, sweep_bounds
from coop_pin.robust.sweep import load_samples, run_sweep


@pytest.fixture(scope="module")
def setup():
    arm = Arm.from_robot("panda")
    return UncertainSet(arm, (0.0, 1.0), (0, 0, 0.05), 0.05, seed=2), nominal_estimate(arm)


def test_interrupted_sweep_resumes_to_the_same_result(setup, tmp_path, capsys):
    uset, est = setup
    assert run_sweep(uset, est, 700, tmp_path / "a", chunk=256, max_chunks=1, n_starts=1) is None  # "killed"
    assert len(list((tmp_path / "a").glob("chunk_*.npz"))) == 1
    assert capsys.readouterr().err == "", "no bar and no message off a terminal for a fresh sweep"
    resumed = run_sweep(uset, est, 700, tmp_path / "a", chunk=256, n_starts=1, progress=True)
    err = capsys.readouterr().err
    assert f"resuming the sweep in {tmp_path / 'a'}: 1 of 3 chunks found" in err, err
    assert "sweep: 100%" in err and "refine: 100%" in err, f"no progress bars when asked: {err!r}"
    whole = run_sweep(uset, est, 700, tmp_path / "b", chunk=256, n_starts=1)
    memory = sweep_bounds(uset, est, 700, chunk=256, n_starts=1)
    for b in (resumed, memory):
        assert b.alpha.sampled == whole.alpha.sampled and b.phi.refined == pytest.approx(whole.phi.refined)
        assert b.failures.count == whole.failures.count
    samples = load_samples(tmp_path / "a")
    assert len(samples["alpha"]) == 700 and samples["alpha"].max() == whole.alpha.sampled
    assert not list((tmp_path / "a").glob("*.tmp")), "temporary files left behind"
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["n_samples"] == 700 and summary["alpha"]["refined"] == pytest.approx(resumed.alpha.refined)


def test_foreign_directory_is_refused(setup, tmp_path):
    uset, est = setup
    run_sweep(uset, est, 100, tmp_path, chunk=64, n_starts=1)
    manifest = (tmp_path / "sweep.json").read_text()
    with pytest.raises(FileFormatError) as err:
        run_sweep(uset, est, 200, tmp_path, chunk=64)
    assert err.value.path == str(tmp_path / "sweep.json")
    assert (tmp_path / "sweep.json").read_text() == manifest, "the refused run must not touch the directory"


def test_cli_bounds(tmp_path, capsys):
    rc = main(["bounds", "xarm7", "--payload", "0:0.5", "--link-error", "0.05", "--samples", "256",
               "--chunk", "128", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0 and "alpha (3.75)" in out and "rho (3.79)" in out and (tmp_path / "summary.json").exists()
    assert main(["bounds", "xarm7", "--payload", "a:b", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coop-pin bounds: error: --payload") and "'a:b'" in err and err.count("\n") == 1


def test_cli_bounds_torque_design(tmp_path, capsys):
    rc = main(["bounds", "panda", "--payload", "0:1", "--samples", "128", "--chunk", "64", "--design", "torque",
               "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0 and "torque-level rho'" in out and "smallest torque limit" in out
