"""The compiled kernels, and the one switch between each of them and its Python reference.

``coop_pin.kernels._kernels`` is the C++ extension built from ``src/cpp/`` on Pinocchio's C++ API
by the project's install (setup.py; docs/compiled.md). It holds one kernel per entry of
:data:`KERNELS`; each has a Python reference elsewhere in the package that stays the documented
oracle of the tests. This module is the only one that imports the extension, and every place that
could run a kernel asks :func:`compiled` for that kernel when it decides:

>>> import coop_pin
>>> with coop_pin.reference():                     # every kernel off: the Python references run
...     pass
>>> with coop_pin.reference("gauss", "step"):      # only these two off
...     pass

or, for a whole process, the environment variable :data:`ENV_VAR` (``COOP_PIN_REFERENCE=1`` or
``all``; a comma-separated list of kernel names; unset, empty or ``0``: none), read once when
coop_pin is imported. :func:`status` says, per kernel, which path runs now and why.

The switch is process-wide (not per thread): :func:`reference` changes it for every thread until
its block ends. This is the bottom layer of the package: it imports only the standard library and
Pinocchio.
"""

from __future__ import annotations

import importlib
import os
from contextlib import contextmanager
from typing import NamedTuple

import pinocchio as pin

KERNELS = {
    "gauss": "structured Gauss solve (2.46)-(2.47) behind constrained_dynamics(method='gauss')",
    "gauss_batch": "the Gauss solve over B states, coop_pin.dynamics.gauss_batch",
    "derivatives": "the Gauss values and their exact partials, system.dynamics_derivatives",
    "derivatives_batch": "the derivatives over B states, coop_pin.dynamics.dynamics_derivatives_batch",
    "step": "one Simulator.step (method='gauss', integrator 'euler' or 'rk4')",
    "lemma3": "Lemma 3's per-sample terms, UncertainSet.terms",
    "arm_terms": "TaskSpaceTracking's per-period model terms",
    "position_impedance": "one period of PositionBasedImpedance",
    "coordinator": "ObjectCoordinator's setpoints (Moore-Penrose distribution, outside a start blend)",
    "planner_knot": "one knot of the planner: dynamics, costs and their derivatives, ClosedChainActionModel",
}
"""Kernel name -> what it computes (docs/compiled.md lists the C++ and the Python reference of each)."""

ENV_VAR = "COOP_PIN_REFERENCE"
ALL = ("1", "all")
NONE = ("", "0")


class UnknownKernelError(ValueError):
    """A kernel name that is not in :data:`KERNELS`, in :data:`ENV_VAR` or given to :func:`reference`.

    Attributes (as :class:`coop_pin.model.errors.InputError`'s, which this layer cannot import)
    ----------
    name : str       where it came from: ``"COOP_PIN_REFERENCE"`` or ``"kernels"``
    value : str      the unknown name
    expected : str   the known names
    """

    def __init__(self, name: str, value, expected: str):
        super().__init__(f"{name}: unknown kernel {value!r}: expected {expected}")
        self.name, self.value, self.expected = name, value, expected


class KernelPath(NamedTuple):
    """Which path one kernel's call sites take now (:func:`status`).

    Attributes
    ----------
    compiled : bool       the kernel runs (where it applies to the inputs)
    switched_by : str     ``""`` (not switched), :data:`ENV_VAR` or ``"reference"`` (:func:`reference`)
    reason : str          in words: the extension's name, the switch, or why the extension is unavailable
    """

    compiled: bool
    switched_by: str
    reason: str


def _load_extension():
    """``(extension, "")``, or ``(None, why not)`` where it is not built or was built against
    another Pinocchio than the one imported."""
    try:
        _kernels = importlib.import_module("coop_pin.kernels._kernels")
    except ImportError as exc:                     # not built (e.g. a plain source checkout)
        return None, f"coop_pin.kernels._kernels is not built ({exc})"
    if _kernels.pinocchio_version != pin.__version__:
        return None, (f"coop_pin.kernels._kernels was built against Pinocchio {_kernels.pinocchio_version}, "
                      f"but Pinocchio {pin.__version__} is imported: reinstall coop_pin")
    return _kernels, ""


EXTENSION, UNAVAILABLE_REASON = _load_extension()
"""The extension module for the callers (None where it is not available), and why not ("" if it is)."""


def _known(names, source: str) -> frozenset:
    """``names`` as a set, after checking each is in :data:`KERNELS`."""
    for name in names:
        if name not in KERNELS:
            raise UnknownKernelError(source, name, f"one of {', '.join(KERNELS)}, or {' / '.join(ALL)} for all")
    return frozenset(names)


def parse_reference(text: str) -> frozenset:
    """The kernels that :data:`ENV_VAR`'s value ``text`` switches to the reference.

    ``"1"`` or ``"all"`` (any case): all; ``""`` or ``"0"``: none; else comma-separated names
    (spaces around them ignored). Raises :class:`UnknownKernelError` for any other name.
    """
    text = text.strip()
    if text.lower() in ALL:
        return frozenset(KERNELS)
    if text in NONE:
        return frozenset()
    return _known([part.strip() for part in text.split(",") if part.strip()], ENV_VAR)


_ENV_TEXT = os.environ.get(ENV_VAR, "")
_FROM_ENV = parse_reference(_ENV_TEXT)
_forced = _FROM_ENV
_COMPILED: dict[str, bool] = {}


def _switch(forced: frozenset) -> None:
    """Make ``forced`` the set of kernels on the reference and refresh the per-kernel answers."""
    global _forced
    _forced = forced
    _COMPILED.update({name: EXTENSION is not None and name not in forced for name in KERNELS})


_switch(_FROM_ENV)


def compiled(kernel: str) -> bool:
    """Whether ``kernel`` (a key of :data:`KERNELS`) runs compiled now: the extension is built
    against this Pinocchio and neither :data:`ENV_VAR` nor :func:`reference` switched it off.

    One dictionary lookup (the hot path of a 1 kHz loop asks it every period); a site still runs
    its reference where the kernel does not apply to its inputs (docs/compiled.md).
    """
    return _COMPILED[kernel]


@contextmanager
def reference(*kernels: str):
    """Run the Python reference of ``kernels`` (names of :data:`KERNELS`; none given: all of them)
    inside the ``with`` block, for every thread; on exit the switch is what it was (blocks nest).

    Raises :class:`UnknownKernelError` for a name that is not a kernel, before switching anything.
    """
    names = _known(kernels, "kernels") if kernels else frozenset(KERNELS)
    saved = _forced
    _switch(saved | names)
    try:
        yield
    finally:
        _switch(saved)


def status() -> dict[str, KernelPath]:
    """Per kernel name, whether its sites run compiled now and why (or why not)."""
    def path(name: str) -> KernelPath:
        switched_by = ENV_VAR if name in _FROM_ENV else "reference" if name in _forced else ""
        if EXTENSION is None:
            return KernelPath(False, switched_by, f"Python reference: {UNAVAILABLE_REASON}")
        if switched_by == ENV_VAR:
            return KernelPath(False, switched_by, f"Python reference: {ENV_VAR}={_ENV_TEXT!r}")
        if switched_by:
            return KernelPath(False, switched_by, "Python reference: inside coop_pin.reference(...)")
        return KernelPath(True, "", f"compiled: {EXTENSION.__name__}")
    return {name: path(name) for name in KERNELS}


__all__ = ["ENV_VAR", "EXTENSION", "KERNELS", "KernelPath", "UNAVAILABLE_REASON", "UnknownKernelError", "compiled",
           "parse_reference", "reference", "status"]
