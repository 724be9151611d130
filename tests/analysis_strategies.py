"""Hypothesis strategies shared by the analysis tests: random 3-D grasp geometries, N = 2..6."""

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def geometries(draw, n_min=2, n_max=6):
    """Grasp vectors r (N, 3) in world axes, m, and a seed for the other random quantities."""
    N = draw(st.integers(n_min, n_max))
    r = draw(hnp.arrays(float, (N, 3), elements=coord))
    return r, draw(st.integers(0, 2**31 - 1))


def random_spd(rng, n, size, lo=0.5, hi=3.0):
    """n random symmetric positive-definite matrices (size x size), eigenvalues in [lo, hi]."""
    out = []
    for _ in range(n):
        Q, _ = np.linalg.qr(rng.normal(size=(size, size)))
        out.append(Q @ np.diag(rng.uniform(lo, hi, size)) @ Q.T)
    return np.array(out)


def ee_inertias(rng, N):
    """Block-diagonal EE inertias M_i = diag(m_i I, J_i) of (2.13), shape (N, 6, 6)."""
    M = np.zeros((N, 6, 6))
    M[:, :3, :3] = rng.uniform(0.5, 5.0, N)[:, None, None] * np.eye(3)
    M[:, 3:, 3:] = random_spd(rng, N, 3)
    return M
