"""The errors coop_pin raises: a small hierarchy whose instances carry the offending fields.

Catch :class:`CoopPinError` for anything the toolkit refuses; tests check the type and the
fields (``err.name``, ``err.value``, ``err.path``, ``err.key``), never the wording.

- :class:`InputError` (also a ``ValueError``): an argument has the wrong shape, type or range;
  carries ``name``, ``value`` and ``expected``.
- :class:`ScenarioError` (an :class:`InputError`): a scenario file is malformed; carries
  ``path`` and ``key`` as well.
- :class:`FileFormatError` (an :class:`InputError`): a results file (trajectory, sweep store)
  is not what it should be; carries ``path``.
- :class:`SingularPoseError` (also a ``ValueError``): an arm's Jacobian has lost rank, so
  M^Lambda (2.10) does not exist; carries ``arm``, ``sigma_min`` and ``tol``.
- :class:`UnreachableGraspError` (also a ``ValueError``): IK cannot put an EE on its grasp;
  carries ``index``, ``arm`` and ``residual``.
- :class:`DriftError` (also a ``RuntimeError``): a simulation left the constraint manifold or
  diverged; carries ``t`` and ``residual``.
"""

from __future__ import annotations

import numpy as np


class CoopPinError(Exception):
    """Base class of every error coop_pin raises on purpose."""


def _show(value) -> str:
    """Short ``repr`` of a value for a message (arrays abbreviated)."""
    if isinstance(value, np.ndarray):
        return np.array2string(value, precision=4, threshold=12)
    text = repr(value)
    return text if len(text) <= 200 else text[:197] + "..."


class InputError(CoopPinError, ValueError):
    """An input is not what the function expects.

    Attributes
    ----------
    name : str       the argument (``"dt"``, ``"q[1]"``, ``"object_wrench"``)
    value : object   what was given
    expected : str   what is accepted, in words (``"a finite number > 0 s"``)
    """

    def __init__(self, name: str, value, expected: str):
        super().__init__(f"{name} = {_show(value)}: expected {expected}")
        self.name, self.value, self.expected = name, value, expected


class ScenarioError(InputError):
    """A scenario file is malformed: ``path`` and the dotted ``key`` (``"arms[1].grasp"``) say where."""

    def __init__(self, path, key: str, message: str, value=None):
        CoopPinError.__init__(self, f"{path}: {key}: {message}")
        self.path, self.key = str(path), key
        self.name, self.value, self.expected = key, value, message


class FileFormatError(InputError):
    """A results file at ``path`` is not a coop_pin file of the expected kind or shape."""

    def __init__(self, path, what: str, expected: str):
        CoopPinError.__init__(self, f"{path}: {what}; expected {expected}")
        self.path = str(path)
        self.name, self.value, self.expected = "path", str(path), expected


class SingularPoseError(CoopPinError, ValueError):
    """An arm's Jacobian has lost rank: the task-space inertia (2.10) is undefined.

    Attributes
    ----------
    arm : str          the arm's name
    sigma_min : float  smallest singular value of its world-axes Jacobian
    tol : float        the arm's ``singular_tol``
    """

    def __init__(self, arm: str, sigma_min: float, tol: float):
        super().__init__(f"arm {arm!r} is at a singular pose: sigma_min(J) = {sigma_min:.3e} < singular_tol = "
                         f"{tol:.1e}; M^Lambda (2.10) does not exist there")
        self.arm, self.sigma_min, self.tol = arm, float(sigma_min), float(tol)


class UnreachableGraspError(CoopPinError, ValueError):
    """Inverse kinematics cannot put end effector ``index`` (arm ``arm``) on its grasp."""

    def __init__(self, index: int, arm: str, residual: float, tol: float):
        super().__init__(f"arm {index} ({arm!r}) cannot reach its grasp: IK residual {residual:.2e} > {tol:.0e}")
        self.index, self.arm, self.residual, self.tol = index, arm, float(residual), float(tol)


class DriftError(CoopPinError, RuntimeError):
    """A simulation left the admissible band: ``residual`` exceeded ``tol`` (or was not finite) at ``t``."""

    def __init__(self, t: float, residual: float, tol: float, what: str = "grasp residual"):
        super().__init__(f"{what} {residual:.3e} exceeds {tol:.1e} at t = {t:.4f} s")
        self.t, self.residual, self.tol, self.what = float(t), float(residual), float(tol), what
