"""Parameter estimators of Appendix A for a linear regression ``y = W theta``.

Both estimators have the form (A.9), ``theta_hat_dot = -P W^T e`` with the prediction error
``e = W theta_hat - y`` (A.7):

- :class:`GradientEstimator`: constant gain ``P`` (A.10), minimizes ``|e|^2`` (A.11);
- :class:`LeastSquaresEstimator`: ``P_dot = -P W^T W P`` (A.13), minimizes the integral of
  ``|e|^2`` (A.14); optionally with forgetting bounded by ``P0`` (cf. Ioannou & Sun,
  *Robust Adaptive Control*, sec. 4.3.6), which restores exponential convergence under PE.

Either may be *normalized*: ``e`` and ``W^T W`` divided by ``m^2 = 1 + |W|_F^2``, which makes
the adaptation rate independent of the signal scale.

:class:`RegressorFilter` is the filter of (A.3)-(A.5) that removes derivatives from a
regression. Estimators are continuous-time: ``derivative(state, W, y)`` returns the state
rate, so they can be integrated together with a plant; :func:`integrate_estimator` integrates
one alone (classical RK4, :func:`coop_pin.sim.integrators.rk4_step`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from coop_pin.model.errors import InputError
from coop_pin.sim.integrators import rk4_step, time_grid


def gain_matrix(gain, n: int, name: str = "gain") -> np.ndarray:
    """A gain given as positive scalar or SPD matrix, as an ``(n, n)`` array.

    Raises
    ------
    InputError
        ``name=name`` unless ``gain`` is a positive scalar or a symmetric positive definite
        ``(n, n)`` matrix.
    """
    g = np.asarray(gain, dtype=float)
    if g.ndim == 0:
        g = g * np.eye(n)
    ok = g.shape == (n, n) and np.all(np.isfinite(g)) and np.allclose(g, g.T)
    if not ok or np.linalg.eigvalsh(g).min() <= 0.0:
        raise InputError(name, gain, f"a positive scalar or a symmetric positive definite ({n}, {n}) matrix")
    return g


def _check_n(n_params) -> int:
    if not isinstance(n_params, (int, np.integer)) or n_params < 1:
        raise InputError("n_params", n_params, "a positive integer")
    return int(n_params)


def _normalizer(W: np.ndarray, normalized: bool) -> float:
    return 1.0 + float(np.sum(W * W)) if normalized else 1.0


class GradientEstimator:
    """Gradient estimator (A.9)-(A.10): ``theta_dot = -P W^T (W theta - y) / m^2``.

    Parameters
    ----------
    n_params : int
    gain : float or ndarray, shape (n_params, n_params)
        Constant positive definite gain ``P_bar``.
    normalized : bool
        Divide by ``m^2 = 1 + |W|_F^2`` (normalized gradient).
    """

    def __init__(self, n_params: int, gain, normalized: bool = False):
        self.n_params = _check_n(n_params)
        self.gain = gain_matrix(gain, self.n_params, "gain")
        self.normalized = bool(normalized)

    def initial_state(self, theta0) -> np.ndarray:
        """State vector, shape (n_params,): the estimate itself."""
        return np.array(theta0, dtype=float).reshape(self.n_params)

    def parameters(self, state: np.ndarray) -> np.ndarray:
        return state[:self.n_params]

    def derivative(self, state, W, y) -> np.ndarray:
        """State rate for regressor ``W`` (m, n_params) and measurement ``y`` (m,)."""
        W = np.atleast_2d(W)
        e = W @ state - y
        return -self.gain @ (W.T @ e) / _normalizer(W, self.normalized)


class LeastSquaresEstimator:
    """Least-squares estimator (A.9) with (A.13), optionally with bounded forgetting.

    ``theta_dot = -P W^T e / m^2`` and
    ``P_dot = beta (P - P P0^-1 P) - P W^T W P / m^2``: ``beta = forgetting = 0`` is (A.13)
    exactly; ``beta > 0`` forgets old data at rate beta but never lets ``P`` exceed ``P0``
    (no covariance wind-up without excitation), giving exponential convergence under PE.

    Two realizations of the same estimator (``information``):

    - covariance form (default): state ``[theta; vec(P)]`` integrated as written above;
    - information form: state ``[vec(Omega); Omega theta]`` with ``Omega = P^-1``,
      ``Omega_dot = beta (P0^-1 - Omega) + W^T W / m^2`` -- linear, hence not stiff for large
      ``P0``; ``theta`` is recovered by a linear solve.

    Parameters
    ----------
    n_params : int
    p0 : float or ndarray, shape (n_params, n_params)
        Initial (and, with forgetting, maximal) gain ``P0``, positive definite.
    forgetting : float
        ``beta >= 0``, 1/s.
    normalized : bool
        Divide by ``m^2 = 1 + |W|_F^2``.
    information : bool
        Use the information-form realization.
    """

    def __init__(self, n_params: int, p0, forgetting: float = 0.0, normalized: bool = False,
                 information: bool = False):
        self.n_params = _check_n(n_params)
        self.p0 = gain_matrix(p0, self.n_params, "p0")
        self.omega0 = np.linalg.inv(self.p0)
        if not np.isfinite(forgetting) or forgetting < 0.0:
            raise InputError("forgetting", forgetting, "a finite number >= 0 (1/s)")
        self.forgetting = float(forgetting)
        self.normalized = bool(normalized)
        self.information = bool(information)

    def initial_state(self, theta0) -> np.ndarray:
        """``[theta; vec(P)]`` or, in information form, ``[vec(Omega); Omega theta]``."""
        theta0 = np.array(theta0, dtype=float).reshape(self.n_params)
        if self.information:
            return np.concatenate([self.omega0.ravel(), self.omega0 @ theta0])
        return np.concatenate([theta0, self.p0.ravel()])

    def parameters(self, state: np.ndarray) -> np.ndarray:
        n = self.n_params
        if self.information:
            return np.linalg.solve(state[:n * n].reshape(n, n), state[n * n:])
        return state[:n]

    def gain(self, state: np.ndarray) -> np.ndarray:
        """The current gain ``P``, shape (n, n)."""
        n = self.n_params
        if self.information:
            return np.linalg.inv(state[:n * n].reshape(n, n))
        return state[n:].reshape(n, n)

    def derivative(self, state, W, y) -> np.ndarray:
        """State rate for regressor ``W`` (m, n_params) and measurement ``y`` (m,)."""
        W = np.atleast_2d(W)
        n, m2, beta = self.n_params, _normalizer(W, self.normalized), self.forgetting
        if self.information:
            Omega = state[:n * n].reshape(n, n)
            theta = np.linalg.solve(Omega, state[n * n:])
            dOmega = beta * (self.omega0 - Omega) + W.T @ W / m2
            db = -beta * (Omega - self.omega0) @ theta + W.T @ y / m2
            return np.concatenate([dOmega.ravel(), db])
        P = state[n:].reshape(n, n)
        PWt = P @ W.T
        dtheta = -PWt @ (W @ state[:n] - y) / m2
        dP = beta * (P - P @ self.omega0 @ P) - PWt @ PWt.T / m2
        return np.concatenate([dtheta, dP.ravel()])


class RegressorFilter:
    """First-order filter ``w(t) = lam exp(-lam t)`` of (A.3), exponentially stable and
    strictly proper, applied to both sides of ``y = W theta`` to give (A.5).

    ``derivative(x_f, x)`` is the rate of the filtered signal ``x_f = w * x``;
    :meth:`filtered_derivative` is ``w * zdot`` from ``z`` alone by the partial integration
    (A.4): ``w * zdot = lam (z(t) - exp(-lam t) z(0)) - lam (w * z)(t)``.
    """

    def __init__(self, bandwidth: float):
        if not np.isfinite(bandwidth) or bandwidth <= 0.0:
            raise InputError("bandwidth", bandwidth, "a finite number > 0 (1/s)")
        self.bandwidth = float(bandwidth)

    def derivative(self, x_filtered, x):
        """``d/dt (w * x) = lam (x - w * x)`` (filter state starts at 0)."""
        return self.bandwidth * (np.asarray(x) - x_filtered)

    def filtered_derivative(self, z, z0, z_filtered, t: float):
        """``(w * zdot)(t)`` without ``zdot``, eq. (A.4)."""
        lam = self.bandwidth
        return lam * (np.asarray(z) - np.exp(-lam * t) * np.asarray(z0)) - lam * np.asarray(z_filtered)


@dataclass(frozen=True)
class EstimationHistory:
    """Estimates over time: ``t`` (T,), ``theta`` (T, n_params)."""

    t: np.ndarray
    theta: np.ndarray


def integrate_estimator(estimator, theta0, signal: Callable, duration: float, dt: float) -> EstimationHistory:
    """Integrate an estimator alone by classical RK4 on a known regression ``signal(t) -> (W, y)``.

    ``duration`` and ``dt`` in s; :class:`~coop_pin.model.errors.InputError` (``name="dt"`` or
    ``"duration"``) unless ``0 < dt <= duration``, both finite.
    """
    t = time_grid(duration, dt)
    x = estimator.initial_state(theta0)
    f = lambda tk, s: estimator.derivative(s, *signal(tk))  # noqa: E731
    out = np.empty((len(t), estimator.n_params))
    out[0] = estimator.parameters(x)
    for k in range(len(t) - 1):
        x = rk4_step(f, t[k], x, dt)
        out[k + 1] = estimator.parameters(x)
    return EstimationHistory(t=t, theta=out)
