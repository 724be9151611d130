"""What the commands share: checks of output paths (before any work) and the run summary."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

from coop_pin.control.tasks import OscillationTask
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError, ScenarioError

DEFAULT_TASK = "lift"   # the object task of a scenario without a ``task`` key


def missing_extra(command: str, require) -> int | None:
    """Call ``require`` (e.g. :func:`coop_pin.optimal.require_crocoddyl`, which raises an
    ``ImportError`` naming the install command when an optional extra is missing); if it raises,
    print its message as the one line ``coop-pin COMMAND: error: ...`` and return the status 2,
    else return None."""
    try:
        require()
    except ImportError as e:
        print(f"coop-pin {command}: error: {e}", file=sys.stderr)
        return 2
    return None


def output_file(option: str, value) -> Path | None:
    """``value`` as a file to write, refused before any work unless its folder exists and is
    writable (no folder is created) and it is not itself a folder; None passes through."""
    if value is None:
        return None
    path = Path(value)
    folder = path.resolve().parent
    if not (folder.is_dir() and os.access(folder, os.W_OK)):
        raise InputError(option, str(value), f"a file in an existing, writable folder ({folder} is not one)")
    if path.is_dir():
        raise InputError(option, str(value), "a file name, not a folder")
    return path


def output_folder(option: str, value, create: bool = False) -> Path:
    """``value`` as a folder to write into: an existing writable folder, or (``create``) one
    that does not exist yet in an existing folder; never an existing file."""
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise InputError(option, str(value), "a folder (it is a file)")
    if not path.exists() and not create:
        raise InputError(option, str(value), "an existing folder")
    writable = path if path.exists() else path.resolve().parent
    if not (writable.is_dir() and os.access(writable, os.W_OK)):
        raise InputError(option, str(value), f"a writable folder ({writable} is not one)")
    return path


def finite(text: str) -> float:
    """argparse ``type``: a finite float (``nan`` and ``inf`` are refused with the option named)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def task_name(option, system, names) -> str:
    """The object task to run: ``option`` (``--task``) if given, else the scenario's ``task`` key,
    else :data:`DEFAULT_TASK`; one of ``names`` (InputError at ``--task``, ScenarioError at the
    scenario's ``task``)."""
    if option is not None:
        return check.one_of("--task", option, names)
    if system.default_task is None:
        return DEFAULT_TASK
    if system.default_task not in names:
        raise ScenarioError(system.scenario_source, "task", f"{system.default_task!r} is not a task; expected one of "
                            f"{', '.join(names)}", system.default_task)
    return system.default_task


def print_header(system, task, settings, duration: float) -> None:
    """The first line of the one run summary of ``coop-pin demo`` and ``coop-pin simulate``,
    printed before the run (so that a progress bar comes after it)."""
    print(f"scenario {system.name!r}, task {task.name!r} ({describe_task(task)}), {duration:g} s at "
          f"{settings.rate:g} Hz, controller {settings.controller} (K_P = {settings.kp:g})", flush=True)


def print_summary(s) -> None:
    """The rest of the one run summary: ``s`` is a :class:`~coop_pin.control.task_run.RunSummary`;
    errors are against the desired object pose, the internal wrench is the Ker G part
    (I - G^+ G) h of the EE wrenches (Theorem 1)."""
    print(f"  object position error     peak {s.position_error_peak:.3e} m    final {s.position_error_final:.3e} m")
    print(f"  object orientation error  peak {s.orientation_error_peak:.3e} rad  final {s.orientation_error_final:.3e} "
          "rad")
    print(f"  peak internal wrench      {s.internal_force_peak:.3e} N, {s.internal_torque_peak:.3e} N m (Ker G part)")
    print(f"  max grasp residual        {s.residual_peak:.3e} (m and rad, log6 norm)")
    print(f"  wall time                 {s.wall_time:.2f} s, real-time factor {s.realtime_factor:.2f}")


def describe_task(task) -> str:
    """E.g. ``move 0.20 m along (0, 0, 1), rotate 30 deg about (0, 1, 0), in 3 s``, or for an
    oscillation ``oscillate 0.3, 0.2 rad about world x, y at 0.4, 0.7 Hz``."""
    if isinstance(task, OscillationTask):
        a, f = task.amplitude, task.frequency
        return f"oscillate {a[0]:.3g}, {a[1]:.3g} rad about world x, y at {f[0]:.3g}, {f[1]:.3g} Hz"
    distance = float(np.linalg.norm(task.delta))
    if distance == 0.0 and task.angle == 0.0:
        return "hold the initial pose"
    direction = task.delta / distance if distance > 0 else task.delta
    return (f"move {distance:.2f} m along {_vec(direction)}, rotate {np.degrees(task.angle):.0f} deg about "
            f"{_vec(task.axis)}, in {task.T:g} s")


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.3g}" for x in np.asarray(v, dtype=float) + 0.0) + ")"
