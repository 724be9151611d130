"""``coop-pin impedance``: Theorem 5 for a scenario from the command line."""

from pathlib import Path

from coop_pin.cli import main

SCENARIO = str(Path(__file__).parents[1] / "robots" / "dual_panda_beam.toml")


def test_impedance_prints_the_nominal_3_4_1_values(capsys):
    assert main(["impedance", SCENARIO]) == 0
    out = capsys.readouterr().out
    for text in ("21.75", "4.346", "77.6", "600.", "196.", "|dp| <= 16.67 mm"):
        assert text in out, text


def test_impedance_names_bad_gains(capsys):
    assert main(["impedance", SCENARIO, "--k", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("coop-pin impedance: error: k = 0.0") and err.count("\n") == 1, err
