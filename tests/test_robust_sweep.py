"""The Lemma 3 sweep as a campaign: resume after interruption, refusal of a foreign store, CLI."""

import json
import shutil
import warnings

import numpy as np
import pytest
import zarr
from scipy.stats import qmc

from coop_pin.cli import main
from coop_pin.experiments.campaigns import lemma3_spec, read_results, run_campaign, store_status, sweep_store_bounds
from coop_pin.experiments.campaigns.lemma3_chunks import ROW
from coop_pin.model.arm import Arm
from coop_pin.model.errors import FileFormatError
from coop_pin.robust import nominal_estimate
from coop_pin.robust.sweep import UncertainSet, sobol_points, sweep_bounds


@pytest.fixture(scope="module")
def setup():
    arm = Arm.from_robot("panda")
    uset = UncertainSet(arm, (0.0, 1.0), (0, 0, 0.05), 0.05, seed=2)
    return uset, nominal_estimate(arm), lemma3_spec("panda", (0.0, 1.0), (0, 0, 0.05), 0.05, 700, seed=2, chunk=256)


def interrupt(store, jobs) -> None:
    """What a kill before these jobs' status chunks were written leaves: their chunks gone, status pending."""
    group = zarr.open_group(str(store), mode="r+")
    for i in jobs:
        group["status"][i] = 0
        for _, arr in group["results"].arrays():
            arr[i] = np.nan


def test_interrupted_sweep_resumes_to_the_same_result(setup, tmp_path):
    uset, est, spec = setup
    first = run_campaign(spec, tmp_path / "a", workers=0)
    assert first.computed == [0, 1, 2] and first.skipped == 0
    interrupt(tmp_path / "a", [1, 2])
    assert store_status(tmp_path / "a").pending == 2
    resumed = run_campaign(spec, tmp_path / "a", workers=0)
    assert resumed.computed == [1, 2] and resumed.skipped == 1
    b = sweep_store_bounds(tmp_path / "a", n_starts=1, hops=0)
    memory = sweep_bounds(uset, est, 700, seed=2, chunk=256, n_starts=1, hops=0)   # the in-memory sweep
    assert b.alpha.sampled == memory.alpha.sampled and b.phi.sampled == memory.phi.sampled
    assert b.phi.refined == pytest.approx(memory.phi.refined) and b.failures.count == memory.failures.count
    alpha = read_results(tmp_path / "a")["results/terms"][:, ROW["alpha"]]
    assert alpha.shape == (3, 256) and np.isnan(alpha[2, 700 - 512:]).all() and np.nanmax(alpha) == b.alpha.sampled
    assert np.count_nonzero(~np.isnan(alpha)) == 700 == b.n_samples
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["n_samples"] == 700 and summary["alpha"]["refined"] == pytest.approx(b.alpha.refined)
    assert not list((tmp_path / "a").rglob("*.partial")), "temporary files left behind"


def test_foreign_store_is_refused(setup, tmp_path):
    _, _, spec = setup
    small = lemma3_spec("panda", (0.0, 1.0), (0, 0, 0.05), 0.05, 100, seed=2, chunk=64)
    run_campaign(small, tmp_path / "s", workers=0)
    before = {p: p.stat().st_mtime_ns for p in (tmp_path / "s").rglob("*") if p.is_file()}
    with pytest.raises(FileFormatError) as err:
        run_campaign(spec, tmp_path / "s", workers=0)
    assert err.value.path == str(tmp_path / "s")
    assert before == {p: p.stat().st_mtime_ns for p in (tmp_path / "s").rglob("*") if p.is_file()}, \
        "the refused run must not touch the store"
    (tmp_path / "plain").mkdir()
    with pytest.raises(FileFormatError):
        store_status(tmp_path / "plain")
    (tmp_path / "plain" / "notes.txt").write_text("mine")
    with pytest.raises(FileFormatError):                                # a folder with other files is refused
        run_campaign(small, tmp_path / "plain", workers=0)
    assert [p.name for p in (tmp_path / "plain").iterdir()] == ["notes.txt"]
    group = zarr.open_group(str(tmp_path / "s"), mode="r+")
    attrs = group.attrs["coop_pin_campaign"]
    group.attrs["coop_pin_campaign"] = {**attrs, "shapes": {"alpha": [64], "top_alpha_x": [32, 15]}}  # a layout
    with pytest.raises(FileFormatError, match="top_alpha_x"):                # of one array per quantity
        sweep_store_bounds(tmp_path / "s")
    group.attrs["coop_pin_campaign"] = attrs
    shutil.rmtree(tmp_path / "s" / "results" / "terms" / "c")           # chunks lost: the sweep is incomplete
    interrupt(tmp_path / "s", [0])
    with pytest.raises(FileFormatError):
        sweep_store_bounds(tmp_path / "s")


def test_cli_bounds(tmp_path, capsys):
    args = ["bounds", "xarm7", "--payload", "0:0.5", "--link-error", "0.05", "--samples", "256", "--chunk", "128",
            "--starts", "2", "--hops", "0", "--out", str(tmp_path / "b.zarr"), "--workers", "0"]
    (tmp_path / "b.zarr").mkdir()                                        # an empty folder becomes the store
    rc = main(args)
    rate, out = capsys.readouterr().out.split("\n", 1)
    assert rc == 0 and "alpha (3.75)" in out and "rho (3.79)" in out and (tmp_path / "b.zarr" / "summary.json").exists()
    assert rate.startswith("sweep: 256 samples in ") and "samples/s (this process)" in rate
    assert store_status(tmp_path / "b.zarr").done == 2
    assert main(args) == 0 and capsys.readouterr().out == out, "a finished sweep rerun gives the same report"
    assert main(["campaign", "report", str(tmp_path / "b.zarr")]) == 0
    report = capsys.readouterr().out
    assert "256 samples" in report and "(3.75) fails" in report
    assert main(["bounds", "xarm7", "--payload", "a:b", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coop-pin bounds: error: --payload") and "'a:b'" in err and err.count("\n") == 1


def test_cli_bounds_torque_design(tmp_path, capsys):
    rc = main(["bounds", "panda", "--payload", "0:1", "--samples", "128", "--chunk", "64", "--design", "torque",
               "--starts", "2", "--hops", "0", "--out", str(tmp_path), "--workers", "0"])
    out = capsys.readouterr().out
    assert rc == 0 and "torque-level rho'" in out and "smallest torque limit" in out


def test_cli_bounds_runs_on_every_core_by_default(tmp_path, monkeypatch):
    """Without --workers the sweep's campaign gets workers=None: a local cluster of one process per core."""
    seen = {}

    def recorded(spec, store, workers, scheduler):
        seen["workers"] = workers
        raise KeyboardInterrupt

    monkeypatch.setattr("coop_pin.cli.bounds.run_campaign", recorded)
    assert main(["bounds", "panda", "--samples", "10", "--out", str(tmp_path / "s")]) == 130
    assert seen == {"workers": None}


def test_sobol_points_of_a_chunk_are_those_after_scipy_fast_forward():
    """sobol_points skips to ``start`` by the Gray-code state (sweep._skip), not scipy's loop over the
    skipped points: the points are, bit for bit, those of scipy's engine after ``fast_forward(start)``,
    at chunk starts, odd starts and the first points, in 15 and 14 dimensions."""
    for dim in (15, 14):
        for start in (1, 2, 3, 7, 8, 1000, 12345, 65536, 5 * 65536, 2**20 + 17):
            engine = qmc.Sobol(dim, scramble=True, seed=4)
            engine.fast_forward(start)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                expected = engine.random(64)
            assert sobol_points(dim, start, 64, 4).tobytes() == expected.tobytes(), (dim, start)
