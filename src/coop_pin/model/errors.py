"""The errors coop_pin raises: a small hierarchy whose instances carry the offending fields.

Catch :class:`CoopPinError` for anything the toolkit refuses; tests check the type and the
fields (``err.name``, ``err.value``, ``err.path``, ``err.key``), never the wording.

- :class:`InputError` (also a ``ValueError``): an argument has the wrong shape, type or range;
  carries ``name``, ``value`` and ``expected``.
- :class:`ScenarioError` (an :class:`InputError`): a scenario file is malformed; carries
  ``path`` and ``key`` as well.
- :class:`FileFormatError` (an :class:`InputError`): a results file (trajectory, sweep store)
  is not what it should be; carries ``path``.
- :class:`MeshError` (an :class:`InputError`): a mesh file does not bound a solid; carries
  ``path`` and ``reason``.
- :class:`SingularPoseError` (also a ``ValueError``): an arm's Jacobian has lost rank, so
  M^Lambda (2.10) does not exist; carries ``arm``, ``sigma_min`` and ``tol``.
- :class:`UnreachableGraspError` (also a ``ValueError``): IK cannot put an EE on its grasp;
  carries ``index``, ``arm`` and ``residual``.
- :class:`UnreachableTaskError` (also a ``ValueError``): an object task leaves the arms' reach
  along its path; carries ``task``, ``t``, ``position``, ``index``, ``arm`` and ``residual`` (IK)
  or ``sigma_min`` (near a singularity).
- :class:`DriftError` (also a ``RuntimeError``): a simulation left the constraint manifold or
  diverged; carries ``t``, ``residual`` and ``arm`` (None: the whole chain).
- :class:`CoopPinWarning` (a ``UserWarning``): a legal but questionable setting.
- :class:`ServerStartError` (also a ``RuntimeError``): the meshcat server process did not come
  up; carries ``returncode`` (None: it stayed silent and was killed), ``stderr``, ``timeout``.
- :class:`ModelMismatchError` (also a ``ValueError``): a model exported to another simulator
  (MuJoCo) does not reproduce coop_pin's dynamics or kinematics; carries ``quantity``, ``error``
  and ``tol``.
"""

from __future__ import annotations

import numpy as np


class CoopPinError(Exception):
    """Base class of every error coop_pin raises on purpose.

    Instances pickle with their message and fields (a process pool hands a worker's error back to
    its parent by pickling it; the subclasses' constructors take other arguments than ``args``)."""

    def __reduce__(self):
        return _rebuild, (type(self), self.args, self.__dict__)


def _rebuild(cls: type, args: tuple, fields: dict) -> CoopPinError:
    """An error of class ``cls`` with message arguments ``args`` and attributes ``fields``, its constructor bypassed."""
    error = cls.__new__(cls)
    Exception.__init__(error, *args)
    error.__dict__.update(fields)
    return error


def _show(value) -> str:
    """Short ``repr`` of a value for a message (arrays abbreviated, with their shape)."""
    if isinstance(value, np.ndarray):
        text = np.array2string(value, precision=4, threshold=12)
        return text if value.ndim == 0 else f"{text} (shape {value.shape})"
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
    """A scenario file is malformed: ``path`` and the dotted ``key`` (``"arms[1].grasp"``) say where;
    for an unknown key, ``closest`` is the nearest known one (dotted, ``"gravity"``), else None."""

    def __init__(self, path, key: str, message: str, value=None, closest: str | None = None):
        CoopPinError.__init__(self, f"{path}: {key}: {message}")
        self.path, self.key, self.closest = str(path), key, closest
        self.name, self.value, self.expected = key, value, message


class FileFormatError(InputError):
    """A results file at ``path`` is not a coop_pin file of the expected kind or shape."""

    def __init__(self, path, what: str, expected: str):
        CoopPinError.__init__(self, f"{path}: {what}; expected {expected}")
        self.path = str(path)
        self.name, self.value, self.expected = "path", str(path), expected


class MeshError(InputError):
    """The mesh at ``path`` does not bound a solid: ``reason`` is ``"unreadable"``, ``"open"`` (an
    edge that does not join exactly two faces), ``"winding"`` (neighbours wound oppositely),
    ``"inside_out"`` (normals inward) or ``"flat"`` (no volume); ``detail`` says it in words."""

    def __init__(self, path, reason: str, detail: str):
        CoopPinError.__init__(self, f"{path}: {detail}")
        self.path, self.reason, self.detail = str(path), reason, detail
        self.name, self.value, self.expected = "mesh", str(path), "a closed, consistently wound, outward mesh"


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


class UnreachableTaskError(CoopPinError, ValueError):
    """Object task ``task`` leaves the arms' reach at time ``t``: arm ``index`` (``arm``) cannot
    reach its grasp there (``residual`` > ``tol``, inverse kinematics), or it comes near a
    singularity (``sigma_min`` < ``tol``).

    Attributes
    ----------
    task : str
    t : float                       s
    position : ndarray, shape (3,)  desired object COM, world axes, m
    index : int                     the arm, 0-based
    arm : str                       its name
    tol : float                     IK tolerance (m, rad) or the smallest sigma_min(J) accepted
    residual : float or None        the IK residual, when the grasp is out of reach
    sigma_min : float or None       sigma_min(J) of the arm, when it is near a singularity
    """

    def __init__(self, task: str, t: float, position, index: int, arm: str, tol: float,
                 residual: float | None = None, sigma_min: float | None = None):
        position = np.asarray(position, dtype=float)
        why = (f"cannot reach its grasp: IK residual {residual:.2e} > {tol:.0e}" if sigma_min is None
               else f"is near a singularity: sigma_min(J) = {sigma_min:.3g} < {tol:g}")
        super().__init__(f"task {task!r} is not reachable: at t = {t:.3f} s (object at "
                         f"{np.array2string(position, precision=3)}) arm {index} ({arm!r}) {why}")
        self.task, self.t, self.position, self.index, self.arm = task, float(t), position, index, arm
        self.tol, self.residual, self.sigma_min = float(tol), residual, sigma_min


class DriftError(CoopPinError, RuntimeError):
    """A simulation left the admissible band: ``residual`` exceeded ``tol`` (or was not finite) at
    ``t``; ``arm`` is the arm (0-based) where that was seen, None when it concerns the whole chain."""

    def __init__(self, t: float, residual: float, tol: float, what: str = "grasp residual", arm: int | None = None):
        text = (f"{what} is not finite at t = {t:.4f} s" if not np.isfinite(residual)
                else f"{what} {residual:.3e} exceeds {tol:.1e} at t = {t:.4f} s")
        super().__init__(text)
        self.t, self.residual, self.tol, self.what, self.arm = float(t), float(residual), float(tol), what, arm


class ConvergenceError(CoopPinError, RuntimeError):
    """An optimizer stopped without meeting its stopping criterion: after ``iterations`` the
    criterion was ``stop`` (> ``tol``), or the result is not feasible; ``saved`` says what was
    written (or None)."""

    def __init__(self, solver: str, iterations: int, stop: float, tol: float, feasible: bool, saved: str | None = None):
        why = f"stopping criterion {stop:.3e} > {tol:.1e}" if feasible else "the result is not feasible"
        text = f"{solver} did not converge in {iterations} iterations ({why})"
        super().__init__(text + (f"; {saved}" if saved else ""))
        self.solver, self.iterations, self.stop, self.tol = solver, int(iterations), float(stop), float(tol)
        self.feasible, self.saved = bool(feasible), saved


class CoopPinWarning(UserWarning):
    """A legal but questionable setting (e.g. a control rate far below the loop's bandwidth)."""


class ServerStartError(CoopPinError, RuntimeError):
    """The meshcat server process did not announce its URLs.

    Attributes
    ----------
    returncode : int or None
        Its exit code, or None when it stayed silent for ``timeout`` s and was killed.
    stderr : str
        The end of what it wrote to stderr (empty when it was killed silent).
    timeout : float
        The start-up limit, s.
    """

    def __init__(self, returncode: int | None, stderr: str, timeout: float):
        if returncode is None:
            text = f"the meshcat server did not announce its URLs within {timeout:g} s; it was killed"
        else:
            text = f"the meshcat server exited before announcing its URLs (exit code {returncode}): {stderr}"
        super().__init__(text)
        self.returncode, self.stderr, self.timeout = returncode, stderr, float(timeout)


class ModelMismatchError(CoopPinError, ValueError):
    """An exported model differs from coop_pin's: the largest ``error`` of ``quantity`` (e.g.
    ``"M(q)"``, ``"bias forces"``, ``"EE poses"``) over the sampled states exceeds ``tol``."""

    def __init__(self, quantity: str, error: float, tol: float):
        super().__init__(f"exported model: {quantity} differs from coop_pin's by {error:.3e} > {tol:.1e}")
        self.quantity, self.error, self.tol = quantity, float(error), float(tol)
