"""The ``coop-pin`` command line: robots and inspect."""

import re
from pathlib import Path

from coop_pin.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_robots_lists_every_registered_arm(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in ("panda", "xarm7", "baxter_left", "baxter_right"):
        assert re.search(rf"^{name}\s+7\s", out, re.M), f"{name} missing from:\n{out}"


def test_inspect_reports_closure_residual_below_1e_10(capsys):
    assert main(["inspect", str(ROOT / "robots" / "dual_panda_beam.toml")]) == 0
    out = capsys.readouterr().out
    residuals = [float(x) for x in re.findall(r"^\s+arm \d.*closure residual ([0-9.e+-]+)", out, re.M)]
    assert len(residuals) == 2 and max(residuals) <= 1e-10, out
    assert "rank 6" in out and "sigma_min(J)" in out and "eig(M^Lambda)" in out


def test_inspect_of_a_missing_file_is_a_clear_error(capsys):
    assert main(["inspect", "no/such.toml"]) == 2
    assert "no/such.toml does not exist" in capsys.readouterr().err
