"""Input checks shared by the analysis modules: clear errors before any work starts."""

from __future__ import annotations

import numpy as np

BAD_SHAPE = "{name} has shape {shape}; expected {expected}"
NOT_POSITIVE = "{name} must be strictly positive; got {value}"
NOT_SPD = "{name}[{i}] must be symmetric positive definite; its eigenvalues are {eig}"
NOT_FINITE = "{name} must be finite; got {value}"


def array(name: str, value, shape: tuple) -> np.ndarray:
    """``value`` as a float array of ``shape`` (``None`` entries match any size)."""
    a = np.asarray(value, dtype=float)
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        dims = ", ".join("N" if s is None else str(s) for s in shape)
        expected = f"({dims},)" if len(shape) == 1 else f"({dims})"
        raise ValueError(BAD_SHAPE.format(name=name, shape=a.shape, expected=expected))
    if not np.all(np.isfinite(a)):
        raise ValueError(NOT_FINITE.format(name=name, value=a))
    return a


def grasp_vectors(r) -> np.ndarray:
    """Grasp vectors r, shape (N, 3), N >= 1."""
    r = array("r", r, (None, 3))
    if len(r) < 1:
        raise ValueError(BAD_SHAPE.format(name="r", shape=r.shape, expected="(N, 3) with N >= 1"))
    return r


def positive(name: str, value, n: int | None = None) -> np.ndarray:
    """Strictly positive scalars, shape (n,) (or a scalar when ``n`` is None)."""
    a = array(name, value, () if n is None else (n,))
    if np.any(a <= 0.0):
        raise ValueError(NOT_POSITIVE.format(name=name, value=a))
    return a


def spd(name: str, value, n: int, size: int) -> np.ndarray:
    """A stack of n symmetric positive-definite matrices, shape (n, size, size)."""
    a = array(name, value, (n, size, size))
    for i, Ai in enumerate(a):
        eig = np.linalg.eigvalsh(0.5 * (Ai + Ai.T))
        if not np.allclose(Ai, Ai.T, atol=1e-12 * max(1.0, np.abs(Ai).max())) or eig.min() <= 0.0:
            raise ValueError(NOT_SPD.format(name=name, i=i, eig=eig))
    return a
