"""Small dense solves for the 1 kHz control path (6 x 6 and 7 x 7 systems)."""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dgesv


def solve_small(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A^-1 B`` by LAPACK's LU (``gesv``, as :func:`numpy.linalg.solve`) without numpy's
    per-call overhead (about 1 us instead of 4 us for 6 x 6); raises LinAlgError if singular.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n,) or (n, k)
    """
    _, _, x, info = dgesv(A, B)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular matrix in solve_small (LAPACK gesv info = {info})")
    return x
