"""Input checks every layer shares: each returns the checked value or raises
:class:`~coop_pin.model.errors.InputError` naming the argument, the value and what is accepted.

Use them at a function's entry, before any work starts::

    from coop_pin.model import checks as check

    r = check.grasp_vectors(r)                       # (N, 3), N >= 1
    m = check.positive("m", m, len(r))               # (N,) finite and > 0
    dt = check.positive_number("dt", dt, "s")        # a Python float > 0
"""

from __future__ import annotations

import math

import numpy as np

from coop_pin.model.errors import InputError

SYMMETRY_ATOL = 1e-12  # relative to max(1, max|A|): the absolute part of the symmetry test of spd()


def _shape_text(shape: tuple) -> str:
    """``(None, 3)`` -> ``"(N, 3)"``, ``(6,)`` -> ``"(6,)"``, ``()`` -> ``"()"``."""
    dims = ", ".join("N" if s is None else str(s) for s in shape)
    return f"({dims},)" if len(shape) == 1 else f"({dims})"


def array(name: str, value, shape: tuple) -> np.ndarray:
    """``value`` as a finite float array of ``shape`` (``None`` entries match any size).

    Raises
    ------
    InputError
        ``expected`` names the shape; also for entries that are not numbers, NaN or inf.
    """
    expected = f"a finite array of shape {_shape_text(shape)}"
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, value, expected) from None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        raise InputError(name, a, expected)
    if not np.all(np.isfinite(a)):
        raise InputError(name, a, expected)
    return a


def grasp_vectors(r, name: str = "r") -> np.ndarray:
    """Grasp vectors ``r_i`` of N >= 1 end effectors (2.45), shape (N, 3), m."""
    r = array(name, r, (None, 3))
    if len(r) < 1:
        raise InputError(name, r, "a finite array of shape (N, 3) with N >= 1")
    return r


def positive(name: str, value, n: int | None = None) -> np.ndarray:
    """Finite, strictly positive numbers, shape (n,) (a 0-d array when ``n`` is None)."""
    a = array(name, value, () if n is None else (n,))
    if np.any(a <= 0.0):
        raise InputError(name, a, "a scalar > 0" if n is None else f"{n} numbers > 0")
    return a


def positive_number(name: str, value, unit: str = "") -> float:
    """A finite real number > 0 (a bool is not a number here), as a Python float.

    ``unit`` (e.g. ``"s"``, ``"kg"``) only goes into the error's ``expected``.
    """
    expected = f"a finite number > 0{' ' + unit if unit else ''}"
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(name, value, expected)
    if not (math.isfinite(value) and value > 0):
        raise InputError(name, value, expected)
    return float(value)


def spd(name: str, value, n: int | None, size: int) -> np.ndarray:
    """A stack of n symmetric positive-definite matrices, shape (n, size, size), or one
    matrix, shape (size, size), when ``n`` is None.

    Symmetric means ``np.allclose(A, A^T)`` with ``atol = SYMMETRY_ATOL max(1, max|A|)``;
    positive definite means the smallest eigenvalue of the symmetric part is > 0.
    ``InputError.name`` is ``"name[i]"`` for the first matrix of a stack that fails.
    """
    if n is None:
        return _spd_matrix(name, array(name, value, (size, size)))
    a = array(name, value, (n, size, size))
    for i, Ai in enumerate(a):
        _spd_matrix(f"{name}[{i}]", Ai)
    return a


def _spd_matrix(name: str, A: np.ndarray) -> np.ndarray:
    sym = np.allclose(A, A.T, atol=SYMMETRY_ATOL * max(1.0, np.abs(A).max()))
    if not sym or np.linalg.eigvalsh(0.5 * (A + A.T))[0] <= 0.0:
        raise InputError(name, A, f"a symmetric positive definite {A.shape} matrix")
    return A


def one_of(name: str, value, choices):
    """``value`` if it is one of ``choices`` (names of methods, tasks, controllers...), else raise."""
    if value not in choices:
        raise InputError(name, value, f"one of {', '.join(map(repr, choices))}")
    return value
