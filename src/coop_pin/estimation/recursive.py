"""Recursive SE(3) estimation of relative grasps, one update per control period (4.14)-(4.25).

The online counterpart of :mod:`.cascaded` (beyond the thesis, which analyses
identifiability only): the relative grasp of EE j with respect to the leader EE 1 -- rotation
``1R_j`` and displacement ``^1 r_1j`` -- from the local EE twists each arm measures with its
own joint encoders (:func:`coop_pin.estimation.cascaded.ee_local_twists`), in cascade:

1. orientation by (4.14) ``^1 omega = 1R_j ^j omega``, multiplicative: with
   ``1R_j = exp(S(phi)) 1R_j_hat`` and ``a = 1R_j_hat ^j omega``, the prediction error is
   ``^1 omega - a = -S(a) phi + O(|phi|^2)``, the regression (4.19) with regressor ``-S(a)``;
   each period one least-squares step on the error state ``phi`` (prior 0) and the rotation
   retracted, ``1R_j_hat <- exp(S(phi_hat)) 1R_j_hat``, so the estimate stays on SO(3);
2. displacement by the velocity form of (4.22), ``1R_j ^j v_j - ^1 v_1 = S(^1 omega) r_1j``
   (rigid transport (2.31)), with the rotation just updated, the same error-state step.

Each step is the least-squares estimator of Appendix A with bounded forgetting in
information form (:class:`~coop_pin.estimation.estimators.LeastSquaresEstimator`, (A.9),
(A.13)) integrated over one period with the regression held (RK4,
:func:`coop_pin.sim.integrators.rk4_step`). Both regressors share the Gram
``int S(omega)^T S(omega)`` (4.20), so one online PE monitor (A.12) on ``S(^1 omega)`` over the
last ``window`` seconds gates both: while ``lambda_min / max(lambda_max, 1) < min_excitation``,
or before one window of data exists, nothing is updated (neither estimates nor information),
so a non-exciting motion leaves the estimates and the gains where they were.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.estimation.estimators import LeastSquaresEstimator
from coop_pin.estimation.excitation import orientation_regressor
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.sim.integrators import check_dt, rk4_step


class WindowedGram:
    """Online windowed Gram (A.12) of ``S(omega)`` over the last ``window`` s, trapezoidal rule.

    After ``K = round(window / dt)`` intervals it equals
    :func:`coop_pin.estimation.excitation.pe_measure`'s Gram of the same samples.
    """

    def __init__(self, window: float, dt: float):
        self.K = max(1, int(round(check.positive_number("window", window, "s") / dt)))
        self.dt, self._ring, self._n = dt, np.zeros((self.K, 3, 3)), 0
        self.gram, self._last = np.zeros((3, 3)), None

    def add(self, omega) -> None:
        """Append the sample ``omega`` (3,) taken ``dt`` after the previous one."""
        W = orientation_regressor(omega)
        WtW = W.T @ W
        if self._last is not None:
            slot = self._n % self.K
            new = 0.5 * self.dt * (WtW + self._last)
            self.gram += new - self._ring[slot]
            self._ring[slot], self._n = new, self._n + 1
        self._last = WtW

    @property
    def full(self) -> bool:
        """Whether one whole window of intervals has been seen."""
        return self._n >= self.K

    def eigenvalues(self) -> tuple[float, float]:
        """``(lambda_min, lambda_max)`` of the current windowed Gram, rad^2/s."""
        eig = np.linalg.eigvalsh(0.5 * (self.gram + self.gram.T))
        return float(eig[0]), float(eig[-1])


@dataclass(frozen=True)
class MonitorState:
    """The PE monitor (A.12) after the latest sample.

    Attributes
    ----------
    t : float
        Time of the latest sample, s.
    lambda_min, lambda_max : float
        Extreme eigenvalues of the Gram of ``S(^1 omega)`` over the last ``window`` s, rad^2/s.
    excited : bool
        ``window_full and lambda_min / max(lambda_max, 1) >= min_excitation``: this sample updated.
    window_full : bool
        One whole window of data exists.
    updates : int
        Periods with an update so far.
    """

    t: float
    lambda_min: float
    lambda_max: float
    excited: bool
    window_full: bool
    updates: int


class RecursiveGraspEstimator:
    """Relative grasps ``1M_j`` (j = 2..N) of the followers in the leader EE 1's frame.

    Parameters
    ----------
    R0 : ndarray, shape (N-1, 3, 3)
        Initial ``1R_j_hat`` (rotation matrices).
    r0 : ndarray, shape (N-1, 3)
        Initial ``^1 r_1j_hat``, EE 1 axes, m.
    dt : float
        Sample period (the control period), s.
    p0_rotation, p0_displacement : float
        Initial and maximal gains ``P0`` of the two least-squares steps (rad^2 and m^2 per
        unit information); large values trust the data over the initial guess.
    forgetting : float
        ``beta >= 0`` of the bounded forgetting, 1/s.
    window : float
        ``Delta T`` of the PE monitor (A.12), s.
    min_excitation : float
        Threshold on ``lambda_min / max(lambda_max, 1)`` (dimensionless).
    """

    def __init__(self, R0, r0, dt: float, p0_rotation: float = 1e6, p0_displacement: float = 1e6,
                 forgetting: float = 5.0, window: float = 0.5, min_excitation: float = 1e-3):
        self.r = check.array("r0", r0, (None, 3)).copy()
        self.R = check.array("R0", R0, (len(self.r), 3, 3)).copy()
        if not np.allclose(self.R @ np.swapaxes(self.R, 1, 2), np.eye(3), atol=1e-9) or len(self.r) < 1:
            raise InputError("R0", R0, f"{len(self.r)} >= 1 rotation matrices (orthonormal within 1e-9)")
        self.dt = check_dt(dt)
        self.min_excitation = check.positive_number("min_excitation", min_excitation)
        self._ls = [LeastSquaresEstimator(3, p0, forgetting, normalized=True, information=True)
                    for p0 in (p0_rotation, p0_displacement)]
        self._info = np.array([[ls.omega0] * len(self.r) for ls in self._ls])    # (2, N-1, 3, 3)
        self.gram = WindowedGram(window, self.dt)
        self.monitor = MonitorState(0.0, 0.0, 0.0, False, False, 0)

    def update(self, t: float, twists) -> MonitorState:
        """One period with the local EE twists ``[v; omega]`` (N, 6), each in its own EE frame.

        Returns the :class:`MonitorState`; the estimates changed only if ``excited``.
        """
        tw = check.array("twists", twists, (len(self.r) + 1, 6))
        v1, w1 = tw[0, :3], tw[0, 3:]
        self.gram.add(w1)
        lo, hi = self.gram.eigenvalues()
        excited = self.gram.full and lo / max(hi, 1.0) >= self.min_excitation
        if excited:
            for j in range(len(self.r)):
                self._update_follower(j, v1, w1, tw[j + 1])
        self.monitor = MonitorState(float(t), lo, hi, bool(excited), self.gram.full,
                                    self.monitor.updates + int(excited))
        return self.monitor

    def _update_follower(self, j: int, v1, w1, tw_j) -> None:
        """The cascade for follower j: rotation (4.14) first, then displacement (4.22)."""
        a = self.R[j] @ tw_j[3:]
        phi = self._step(0, j, -orientation_regressor(a), w1 - a)
        self.R[j] = pin.exp3(phi) @ self.R[j]
        W = orientation_regressor(w1)
        self.r[j] += self._step(1, j, W, self.R[j] @ tw_j[:3] - v1 - W @ self.r[j])

    def _step(self, which: int, j: int, W, e) -> np.ndarray:
        """One least-squares period on the error state (prior 0) with regressor W (3, 3) and
        prediction error e (3,); keeps the new information, returns the correction (3,)."""
        ls = self._ls[which]
        x0 = np.concatenate([self._info[which, j].ravel(), np.zeros(3)])
        x = rk4_step(lambda _t, s: ls.derivative(s, W, e), 0.0, x0, self.dt)
        self._info[which, j] = x[:9].reshape(3, 3)
        return ls.parameters(x)

    def correct(self, measured, gain: float) -> None:
        """Move every estimate the fraction ``gain`` (0 < gain <= 1) toward a measured relative grasp.

        ``1R_j_hat <- exp(gain log3(1R_j^m 1R_j_hat^T)) 1R_j_hat``,
        ``^1 r_1j_hat <- ^1 r_1j_hat + gain (^1 r_1j^m - ^1 r_1j_hat)``: one period of a first-order
        pull toward ``measured`` (list of N-1 pinocchio.SE3, ``1M_j^m`` in EE 1's frame, e.g. the
        relative EE poses the encoders give, ``wMee_1^-1 wMee_j``: the closure, docs/estimation.md).
        The least-squares information is left as it is.
        """
        if len(measured) != len(self.r):
            raise InputError("measured", len(measured), f"{len(self.r)} relative grasps (one per follower)")
        gain = check.positive_number("gain", gain)
        if gain > 1.0:
            raise InputError("gain", gain, "a fraction of the way, 0 < gain <= 1")
        for j, M in enumerate(measured):
            self.R[j] = pin.exp3(gain * pin.log3(M.rotation @ self.R[j].T)) @ self.R[j]
            self.r[j] += gain * (M.translation - self.r[j])

    def relative_grasps(self) -> list[pin.SE3]:
        """``1M_j_hat`` for j = 2..N."""
        return [pin.SE3(R, r) for R, r in zip(self.R, self.r)]

    def object_grasps(self, oM1: pin.SE3) -> list[pin.SE3]:
        """All grasps in the object frame, ``[oM1, oM1 1M_2_hat, ...]``: the leader's grasp
        ``oM1`` defines the object frame (it is not identifiable from relative motion)."""
        return [pin.SE3(oM1)] + [oM1 * M for M in self.relative_grasps()]
