"""Uncertain arm models: the "true" robot, the estimates Lambda_hat, Gamma_hat of (2.5), and
both evaluated over batches of states.

Lemma 3 (thesis section 3.5) compares the true joint-space model ``Lambda, Gamma`` of (2.4)
with the estimate ``Lambda_hat, Gamma_hat`` used by the feedback linearization (2.5).
:func:`perturbed` builds a true robot from a nominal :class:`~coop_pin.model.arm.Arm` (unknown
payload, link mass and inertia errors); an :class:`Estimate` supplies ``Lambda_hat`` and
``Gamma_hat`` batched over samples, either from a model (:class:`ModelEstimate`) or as the
constant diagonal choice of the robust-control literature (:class:`DiagonalEstimate`).

The batched models (:func:`batch_inertia`, :func:`batch_nonlinear`) are for sweeps of millions
of samples: one Pinocchio call per sample for ``crba`` (its upper triangle, symmetrized here in
numpy), and Pinocchio's threaded ``rneaInParallel`` over a ``ModelPool`` for
``Gamma = rnea(q, v, 0)`` (this Pinocchio 4.1 build has no ``crbaInParallel``). One thread by
default: on this shared 2-core machine a second OpenMP thread gained nothing at 50k samples and
cost ~1 ms per call on small batches (spinning threads). Arrays are ``(B, n)`` and
``(B, n, n)``; joint space has no frame, gravity is the arm model's (world axes). With the
compiled extension built, the sweep computes the same models with the same Pinocchio calls
inside its kernel (:mod:`coop_pin.robust.compiled_terms`); these functions are the reference it
is tested against, and ``N_THREADS`` / ``PARALLEL_MIN_BATCH`` set the kernel's threads too.
"""

from __future__ import annotations

import weakref
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError
from coop_pin.model.perturbation import perturbed_arm

N_THREADS = 1
PARALLEL_MIN_BATCH = 1024  # below this, always one thread
_POOLS: weakref.WeakKeyDictionary[Arm, pin.ModelPool] = weakref.WeakKeyDictionary()


def check_batch(arm: Arm, x, what: str) -> np.ndarray:
    """``x`` as a float array of shape (B, n); a wrong shape raises naming it."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != arm.nv:
        raise InputError(what, x.shape, f"shape (B, {arm.nv}) for arm {arm.name!r}")
    return x


def batch_inertia(arm: Arm, q) -> np.ndarray:
    """Joint-space inertia Lambda(q) of (2.4) per sample, shape (B, n, n), symmetric, kg m^2."""
    q = check_batch(arm, q, "q")
    model, data = arm.model, arm.data
    M = np.empty((q.shape[0], arm.nv, arm.nv))
    for i, qi in enumerate(q):
        M[i] = pin.crba(model, data, qi)  # upper triangle only
    return np.triu(M) + np.swapaxes(np.triu(M, 1), 1, 2)


def batch_nonlinear(arm: Arm, q, v, num_threads: int = N_THREADS) -> np.ndarray:
    """Gamma(q, v) of (2.4) per sample (Coriolis, centrifugal, gravity), shape (B, n), N m."""
    q, v = check_batch(arm, q, "q"), check_batch(arm, v, "v")
    if q.shape != v.shape:
        raise InputError("v", v.shape, f"the shape of q, {q.shape}")
    if q.shape[0] < PARALLEL_MIN_BATCH:
        num_threads = 1
    pool = _POOLS.get(arm)
    if pool is None:
        pool = _POOLS[arm] = pin.ModelPool(arm.model, max(2, num_threads))
    zeros = np.zeros((arm.nv, q.shape[0]))
    tau = pin.rneaInParallel(num_threads, pool, np.ascontiguousarray(q.T), np.ascontiguousarray(v.T), zeros)
    return np.ascontiguousarray(np.reshape(tau, (arm.nv, q.shape[0])).T)  # a 1-column result comes back 1-D


def _factors(scale, n: int, rng: np.random.Generator, what: str) -> np.ndarray:
    """Per-body factors: None -> ones; float s -> seeded uniform in [1 - s, 1 + s]; array -> as given."""
    if scale is None:
        return np.ones(n)
    arr = np.asarray(scale, dtype=float)
    if arr.ndim == 0:
        if not 0.0 <= arr < 1.0:
            raise InputError(what, scale, f"a relative error in [0, 1) or {n} factors > 0")
        return rng.uniform(1.0 - arr, 1.0 + arr, n)
    if arr.shape != (n,) or not np.all(arr > 0):
        raise InputError(what, scale, f"a relative error in [0, 1) or {n} factors > 0")
    return arr


def perturbed(arm: Arm, payload_mass: float = 0.0, payload_com=(0.0, 0.0, 0.0), link_mass_scale=None,
              link_inertia_scale=None, seed=None, name: str | None = None) -> Arm:
    """A "true" robot of Lemma 3 drawn around the nominal ``arm``: seeded link errors and a payload.

    The perturbation is :func:`coop_pin.model.perturbation.perturbed_arm`'s (its module
    docstring gives the one meaning of the scales); this function draws the factors.

    Parameters
    ----------
    arm : Arm
        Nominal arm; it is not modified.
    payload_mass : float
        Point mass, kg, rigidly attached to the end effector.
    payload_com : array_like, shape (3,)
        Payload position in the **EE frame**, m.
    link_mass_scale, link_inertia_scale : float or array_like of shape (nbodies,), optional
        A float ``s`` in [0, 1) draws seeded factors uniform in ``[1 - s, 1 + s]`` per body
        (mass factors first); an array gives the factors. They are ``perturbed_arm``'s
        ``mass_scale`` (mass and rotational inertia about the COM together) and
        ``inertia_scale`` (rotational inertia about the COM only).
    seed : int, optional
        Seed of the factors' generator.

    Returns
    -------
    Arm
        Same base, EE frame, gravity and limits; ``name`` defaults to ``arm.name + "~"``.
    """
    nb = arm.model.njoints - 1
    rng = np.random.default_rng(seed)
    fm = _factors(link_mass_scale, nb, rng, "link_mass_scale")
    fi = _factors(link_inertia_scale, nb, rng, "link_inertia_scale")
    return perturbed_arm(arm, fm, fi, payload_mass, payload_com, name)


class Estimate(ABC):
    """Estimated model ``Lambda_hat(q)``, ``Gamma_hat(q, v)`` of (2.5), batched over samples."""

    name: str = "estimate"

    @abstractmethod
    def inertia(self, q: np.ndarray) -> np.ndarray:
        """Lambda_hat, shape (B, n, n), for ``q`` of shape (B, n)."""

    @abstractmethod
    def nonlinear(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Gamma_hat, shape (B, n), for ``q, v`` of shape (B, n)."""


@dataclass
class ModelEstimate(Estimate):
    """Estimate from an arm model: ``Lambda_hat = Lambda_model(q)``, ``Gamma_hat = Gamma_model``."""

    arm: Arm
    name: str = "model"

    def inertia(self, q):
        return batch_inertia(self.arm, q)

    def nonlinear(self, q, v):
        return batch_nonlinear(self.arm, q, v)


@dataclass
class DiagonalEstimate(Estimate):
    """Constant ``Lambda_hat = c I`` (Spong et al., Robot Modeling and Control, (8.75)).

    With ``B_m <= eig(Lambda^-1) <= B_M`` for all q, ``c = 2 / (B_M + B_m)`` gives
    ``||I - Lambda^-1 Lambda_hat|| <= (B_M - B_m) / (B_M + B_m) < 1``. ``Gamma_hat`` comes
    from ``gamma_arm`` (the nominal model), or is zero if it is None.
    """

    c: float
    gamma_arm: Arm | None = None
    name: str = "diagonal"

    @classmethod
    def from_bounds(cls, B_m: float, B_M: float, gamma_arm: Arm | None = None) -> DiagonalEstimate:
        """The choice ``c = 2 / (B_M + B_m)`` for eigenvalue bounds of Lambda^-1 (1/(kg m^2))."""
        if not 0.0 < B_m <= B_M < np.inf:
            if not B_m > 0.0:
                raise InputError("B_m", B_m, "a lower eigenvalue bound of Lambda^-1 > 0, 1/(kg m^2)")
            raise InputError("B_M", B_M, f"an upper eigenvalue bound of Lambda^-1 in [B_m = {B_m!r}, inf)")
        return cls(2.0 / (B_M + B_m), gamma_arm)

    def inertia(self, q):
        q = np.atleast_2d(q)
        return np.broadcast_to(self.c * np.eye(q.shape[1]), (q.shape[0], q.shape[1], q.shape[1])).copy()

    def nonlinear(self, q, v):
        if self.gamma_arm is None:
            return np.zeros(np.atleast_2d(q).shape)
        return batch_nonlinear(self.gamma_arm, q, v)


def as_estimate(estimated) -> Estimate:
    """Wrap an :class:`Arm` into a :class:`ModelEstimate`; pass an :class:`Estimate` through."""
    if isinstance(estimated, Estimate):
        return estimated
    if isinstance(estimated, Arm):
        return ModelEstimate(estimated, name=estimated.name)
    raise TypeError(f"estimated must be an Arm or an Estimate; got {type(estimated).__name__}")


def nominal_estimate(arm: Arm) -> ModelEstimate:
    """Design 1: the nominal model itself (payload and link errors ignored)."""
    return ModelEstimate(arm, name="nominal")


def payload_estimate(arm: Arm, payload_range=(0.0, 3.0), payload_com=(0.0, 0.0, 0.0)) -> ModelEstimate:
    """Design 2: nominal model plus the mid-range payload ``mean(payload_range)`` at ``payload_com``."""
    mid = 0.5 * (float(payload_range[0]) + float(payload_range[1]))
    return ModelEstimate(perturbed(arm, payload_mass=mid, payload_com=payload_com), name=f"nominal+{mid:g}kg")


@dataclass
class FrozenEstimate(Estimate):
    """PD with gravity compensation as an estimate: ``Lambda_hat = Lambda_arm(q_ref)`` (constant)
    and ``Gamma_hat = g_arm(q)`` (gravity only), so (2.5) with (3.71) is
    ``tau = Lambda(q_ref) (xi_dd^d + K e) + g(q)``: constant joint gains, feedforward, gravity."""

    arm: Arm
    q_ref: np.ndarray
    name: str = "PD + gravity"

    def inertia(self, q):
        q = np.atleast_2d(q)
        L0 = batch_inertia(self.arm, np.asarray(self.q_ref, dtype=float)[None])[0]
        return np.broadcast_to(L0, (q.shape[0],) + L0.shape).copy()

    def nonlinear(self, q, v):
        return batch_nonlinear(self.arm, q, np.zeros_like(np.atleast_2d(q)))
