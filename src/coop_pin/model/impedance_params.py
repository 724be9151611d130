"""The impedance parameters of one end effector: the one record of the gains of (2.11).

The task-space impedance of end effector i,

    M_i (xdd_i - xdd_i^d) + D_i (xd_i - xd_i^d) + h_i^K(x_i, x_i^d) = h_i - h_i^d,   (2.11)

has block-diagonal parameters (2.13)-(2.15),

    M_i = diag(m_i I_3, I_i),   D_i = diag(d_i I_3, delta_i I_3),   K_i = diag(k_i I_3, kappa_i I_3),

world axes at the EE origin, rows ``[linear; angular]``; ``k_i`` and ``kappa_i`` also set the
geometrically consistent spring h_i^K (2.16). The controllers (:mod:`coop_pin.control`) use
the 6 x 6 blocks; Theorem 5's apparent object dynamics (3.36)-(3.39)
(:func:`coop_pin.analysis.apparent_dynamics`) takes the per-EE stacks of
:func:`per_ee_arrays`; the Theorem 7 compliance hold uses d, delta, k, kappa only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from coop_pin.model import checks as check

#: units of the scalar parameters, for messages and help texts
UNITS = {"m": "kg", "d": "N s/m", "k": "N/m", "delta": "N m s/rad", "kappa": "N m/rad", "inertia": "kg m^2"}


@dataclass(frozen=True)
class ImpedanceParams:
    """Impedance parameters (2.13)-(2.15) of one end effector.

    The defaults are the gains of the experiment of section 3.4.1: m_i = 10 kg,
    d_i = 180 N s/m, k_i = 300 N/m, J_i = 0.5 I_3 kg m^2, delta_i = 10 N m s/rad,
    kappa_i = 50 N m/rad.

    Attributes
    ----------
    m, d, k : float
        Translational virtual mass (kg), damping (N s/m) and stiffness (N/m).
    inertia : ndarray, shape (3, 3)
        Rotational virtual inertia I_i (J_i in section 3.4.1), kg m^2, world axes,
        symmetric positive definite (constant in world axes, as in (2.11)).
    delta, kappa : float
        Rotational damping (N m s/rad) and stiffness (N m/rad).

    Raises
    ------
    InputError
        Naming the parameter that is not a finite number > 0 (``inertia``: not symmetric
        positive definite).
    """

    m: float = 10.0
    d: float = 180.0
    k: float = 300.0
    inertia: np.ndarray = field(default_factory=lambda: 0.5 * np.eye(3))
    delta: float = 10.0
    kappa: float = 50.0

    def __post_init__(self):
        for name in ("m", "d", "k", "delta", "kappa"):
            object.__setattr__(self, name, check.positive_number(name, getattr(self, name), UNITS[name]))
        object.__setattr__(self, "inertia", check.spd("inertia", self.inertia, None, 3))

    @cached_property
    def M(self) -> np.ndarray:
        """Virtual inertia M_i of (2.13), shape (6, 6)."""
        return _blocks(self.m * np.eye(3), self.inertia)

    @cached_property
    def M_inv(self) -> np.ndarray:
        """Inverse of M_i, shape (6, 6)."""
        return np.linalg.inv(self.M)

    @cached_property
    def D(self) -> np.ndarray:
        """Damping D_i of (2.14), shape (6, 6)."""
        return _blocks(self.d * np.eye(3), self.delta * np.eye(3))

    @cached_property
    def K(self) -> np.ndarray:
        """Stiffness K_i of (2.15), shape (6, 6) (the small-displacement stiffness of (2.16))."""
        return _blocks(self.k * np.eye(3), self.kappa * np.eye(3))


def _blocks(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    X = np.zeros((6, 6))
    X[:3, :3], X[3:, 3:] = A, B
    return X


def per_ee_arrays(params) -> dict[str, np.ndarray]:
    """The parameters of N end effectors stacked per EE, as Theorem 5 (3.36)-(3.39) sums them.

    Parameters
    ----------
    params : sequence of ImpedanceParams, length N
        One per end effector (``[p] * N`` for equal gains).

    Returns
    -------
    dict
        ``m, d, k, delta, kappa``: ndarray (N,) and ``J``: ndarray (N, 3, 3), the keyword
        arguments of :func:`coop_pin.analysis.apparent_dynamics`.
    """
    params = tuple(params)
    stack = {name: np.array([getattr(p, name) for p in params], dtype=float)
             for name in ("m", "d", "k", "delta", "kappa")}
    return {**stack, "J": np.array([p.inertia for p in params], dtype=float).reshape(len(params), 3, 3)}
