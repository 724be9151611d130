"""One error path for the CLI (issue 12): every refused input is one line
``coop-pin CMD: error: ...`` naming the value, file or key, with exit status 2, before any work;
Ctrl-C is status 130 saying what was saved; questionable settings warn in one line."""

import argparse
import re
from pathlib import Path

import numpy as np
import pytest

from coop_pin import CoopPinWarning, DriftError
from coop_pin.cli import build_parser, main
from coop_pin.control.task_run import LoopSettings, run_task
from coop_pin.control.tasks import make_task

ROBOTS = Path(__file__).resolve().parents[1] / "robots"


@pytest.fixture(scope="module")
def panda_npz(tmp_path_factory):
    """A short closed-loop trajectory of the dual-Panda beam, saved as the CLI saves it."""
    path = tmp_path_factory.mktemp("cli") / "panda.npz"
    assert main(["simulate", "dual_panda_beam", "--task", "hold", "--duration", "0.02", "--out", str(path)]) == 0
    return path


def _scenario(tmp_path, old: str, new: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text((ROBOTS / "dual_panda_beam.toml").read_text().replace(old, new, 1))
    return path


CASES = {   # name: argv builder (tmp_path, panda_npz) -> (argv, what the line must name)
    "bounds --chunk 0": lambda d, npz: (["bounds", "panda", "--samples", "10", "--chunk", "0", "--out", str(d / "s")],
                                        "--chunk = 0"),
    "bounds --out a file": lambda d, npz: (["bounds", "panda", "--samples", "10", "--out", str(npz)], str(npz)),
    "planar-adaptive --bias nan": lambda d, npz: (["planar-adaptive", "--bias", "nan"], "--bias"),
    "play on a .toml": lambda d, npz: (["play", str(ROBOTS / "dual_panda_beam.toml"), "--html", str(d / "x.html")],
                                       "dual_panda_beam.toml"),
    "inspect on a binary file": lambda d, npz: (["inspect", str(npz)], str(npz)),
    "simulate --kp 1e9 diverges": lambda d, npz: (["simulate", "dual_panda_beam", "--kp", "1e9", "--duration", "0.05"],
                                                  "diverged: arm 0's torque is not finite at t = 0.0"),
    "play --html in a missing folder": lambda d, npz: (["play", str(npz), "--html", str(d / "no" / "x.html")],
                                                       str(d / "no" / "x.html")),
    "play on other arms": lambda d, npz: (["play", str(npz), "--scenario", "dual_baxter_box", "--html",
                                           str(d / "x.html")], "dual_baxter_box"),
    "inspect NaN q0": lambda d, npz: (["inspect", str(_scenario(d, "q0 = [0.0,", "q0 = [nan,"))], "arms[0].q0"),
    "inspect misspelled key": lambda d, npz: (["inspect", str(_scenario(d, "mass =", "mas ="))], "object.mas"),
    "inspect infinite mass": lambda d, npz: (["inspect", str(_scenario(d, "mass = 1.75", "mass = inf"))],
                                             "object.mass"),
    "inspect negative box": lambda d, npz: (["inspect", str(_scenario(d, "box = [0.03", "box = [-0.03"))],
                                            "object.box"),
    "inspect an unknown name": lambda d, npz: (["inspect", "dual_panda_bean"], "dual_panda_bean"),
    "simulate --duration inf": lambda d, npz: (["simulate", "dual_panda_beam", "--duration", "inf"], "--duration"),
    "an unknown option": lambda d, npz: (["simulate", "dual_panda_beam", "--gain", "3"], "--gain"),
    "optimize --cost unknown": lambda d, npz: (["optimize", "dual_panda_beam", "--cost", "speed=1", "--out",
                                                str(d / "p.npz")], "speed=1"),
    "optimize --dt 0": lambda d, npz: (["optimize", "dual_panda_beam", "--dt", "0", "--out", str(d / "p.npz")], "--dt"),
    "simulate --plan a trajectory": lambda d, npz: (["simulate", "dual_panda_beam", "--plan", str(npz)], str(npz)),
}


def status(argv) -> int:
    """main's exit status, argparse's own exits included."""
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_failure_is_one_line_naming_the_value_with_status_2(case, tmp_path, panda_npz, capsys):
    argv, named = CASES[case](tmp_path, panda_npz)
    before = set(tmp_path.iterdir())
    assert status(argv) == 2
    *warned, err = capsys.readouterr().err.splitlines()      # warnings may come first (--kp 1e9 does warn)
    assert err.startswith(f"coop-pin {argv[0]}: error: "), err
    assert all(w.startswith(f"coop-pin {argv[0]}: warning: ") for w in warned), warned
    assert named in err, f"{named!r} not named in {err!r}"
    assert set(tmp_path.iterdir()) == before, "a refused command created files or folders"


def test_divergence_is_a_drift_error_with_time_and_arm(systems):
    system = systems["dual_panda_beam"]
    with pytest.raises(DriftError) as err, pytest.warns(CoopPinWarning):     # K_P = 1e9 is far too fast for 1 kHz
        run_task(system, make_task("lift", system.object_pose0), 0.05, LoopSettings(kp=1e9), progress=False)
    assert 0.0 < err.value.t < 0.05 and err.value.arm in (0, 1) and not np.isfinite(err.value.residual)


@pytest.mark.parametrize("argv, saved", [
    (["simulate", "dual_panda_beam", "--duration", "0.05"], "nothing was saved"),
    (["bounds", "panda", "--samples", "10", "--out", "SWEEP"], "saved in SWEEP"),
    (["campaign", "run", str(ROBOTS.parent / "campaigns" / "dual_panda_lift_robustness.toml"), "--out", "SWEEP"],
     "saved in SWEEP"),
])
def test_ctrl_c_is_status_130_saying_what_was_saved(argv, saved, tmp_path, capsys, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("coop_pin.cli.simulate.run_task", interrupted)
    monkeypatch.setattr("coop_pin.cli.bounds.run_campaign", interrupted)
    monkeypatch.setattr("coop_pin.cli.campaign.run_campaign", interrupted)
    argv = [str(tmp_path / "s") if a == "SWEEP" else a for a in argv]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert err.startswith(f"coop-pin {argv[0]}: interrupted; ") and err.count("\n") == 1, err
    assert saved.replace("SWEEP", str(tmp_path / "s")) in err, err


def test_a_control_rate_far_below_the_loop_bandwidth_warns(capsys):
    settings = LoopSettings(rate=10.0)
    assert settings.bandwidth() == pytest.approx(np.sqrt(1e3) / (2 * np.pi)), "joint PD (2.7): sqrt(K_P) rad/s"
    with pytest.warns(CoopPinWarning, match="10 Hz"):
        settings.check(1.0)
    assert main(["simulate", "dual_panda_beam", "--task", "hold", "--duration", "0.2", "--rate", "10"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("coop-pin simulate: warning: control rate 10 Hz") and err.count("\n") == 1, err


def test_the_default_rate_does_not_warn(recwarn):
    LoopSettings().check(1.0)
    LoopSettings(controller="task_tracking").check(1.0)
    assert not [w for w in recwarn if issubclass(w.category, CoopPinWarning)]


def test_version(capsys):
    assert status(["--version"]) == 0
    assert re.fullmatch(r"coop-pin \d+\.\d+\.\d+.*\n", capsys.readouterr().out)


def test_every_option_has_help_with_its_default():
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for command, p in sub.choices.items():
        for action in p._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            where = f"coop-pin {command} {'/'.join(action.option_strings) or action.dest}"
            assert action.help, f"{where} has no help"
            if action.option_strings and action.default not in (None, False) and not action.required:
                assert "default" in action.help, f"{where}: help does not give the default {action.default!r}"


def test_demo_and_simulate_print_one_summary_format(tmp_path, capsys):
    from coop_pin.cli.common import print_summary
    from coop_pin.control.task_run import RunSummary

    print_summary(RunSummary(*range(9)))
    labels = [line.split("  ")[1] for line in capsys.readouterr().out.splitlines()]
    assert main(["simulate", "dual_panda_beam", "--task", "hold", "--duration", "0.02"]) == 0
    printed = capsys.readouterr().out
    assert all(label in printed for label in labels), printed


def test_planner_commands_without_crocoddyl_say_how_to_install_it(tmp_path):
    """With the import of crocoddyl made to fail (``sys.modules['crocoddyl'] = None``), the
    planner's commands end with one line naming Crocoddyl and the install command, status 2
    (both commands in one interpreter: its start is the cost)."""
    import subprocess
    import sys

    commands = [["optimize", "dual_panda_beam", "--out", f"{tmp_path}/plan.npz"],
                ["simulate", "dual_panda_beam", "--plan", f"{tmp_path}/plan.npz"]]
    code = ("import sys; sys.modules['crocoddyl'] = None; from coop_pin.cli import main; "
            f"sys.exit(sum(10 ** i * main(argv) for i, argv in enumerate({commands!r})))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    lines = run.stderr.strip().splitlines()
    assert run.returncode == 22, run.stderr                     # each returned 2
    assert [line.split(": error: ")[0] for line in lines] == ["coop-pin optimize", "coop-pin simulate"], run.stderr
    assert all("Crocoddyl" in line and "pip install --no-deps crocoddyl==3.2.1" in line for line in lines)
    assert not (tmp_path / "plan.npz").exists()
