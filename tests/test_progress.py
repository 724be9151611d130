"""Progress bars: drawn on a terminal only, unless asked (True) or refused (False)."""

import sys

import numpy as np
import pytest

from coop_pin.model.progress import progress_bar
from coop_pin.sim.simulator import simulate


@pytest.mark.parametrize("tty, progress, drawn", [
    (False, None, False), (True, None, True), (False, True, True), (True, False, False)])
def test_a_bar_is_drawn_on_a_terminal_or_when_asked(tty, progress, drawn, capsys, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: tty, raising=False)
    with progress_bar(4, "work", "item", progress) as bar:
        bar.update(4)
    err = capsys.readouterr().err
    assert ("work: 100%" in err and "4/4" in err) == drawn, repr(err)


def test_simulate_draws_its_bar_when_asked(systems, capsys):
    system = systems["dual_panda_beam"]
    zero = [np.zeros(arm.nv) for arm in system.arms]
    simulate(system, system.q0, zero, lambda t, q, v: zero, 0.01, 0.002)
    assert capsys.readouterr().err == "", "quiet off a terminal"
    simulate(system, system.q0, zero, lambda t, q, v: zero, 0.01, 0.002, progress=True)
    assert "simulate: 100%" in capsys.readouterr().err
