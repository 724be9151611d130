"""``coop-pin planar-adaptive`` prints the 4.4.5 numbers."""

from coop_pin.cli import main


def test_planar_adaptive_without_adaptation(capsys):
    assert main(["planar-adaptive", "--estimator", "none"]) == 0
    out = capsys.readouterr().out
    assert "goal miss 0.3478 m" in out and "final 0.1400 m" in out, out


def test_planar_adaptive_default_settles(capsys):
    assert main(["planar-adaptive", "--bias", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "EE 3: |r_tilde| settles (1 cm) at 0.9" in out, out
