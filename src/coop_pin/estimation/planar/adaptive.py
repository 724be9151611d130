"""Adaptive cooperative manipulation in SE(2) (Theorem 9, 4.4.5): the force/velocity model
(4.41)-(4.49), the kinematic controller (4.50)-(4.51) and an online grasp estimator.

The object frame is end effector 1's frame (4.50), so ``object_pose`` is EE 1's pose
``(x, y, theta)`` in the world. The true grasp places EE j at ``p_1 + R(theta) r_1j`` with
orientation ``theta + phi_1j``. The arms know only their own frames: the controller uses the
estimates, each arm's desired twist is converted to the world with its true orientation,
and Gauss' principle (4.48) gives the actual motion and forces.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from coop_pin.estimation.estimators import GradientEstimator, LeastSquaresEstimator, gain_matrix
from coop_pin.estimation.planar.controller import desired_ee_twists
from coop_pin.estimation.planar.estimators import (
    PlanarMeasurement,
    ThesisEstimator,
    ThesisPhiEstimator,
    VelocityRegressionEstimator,
)
from coop_pin.estimation.planar.kinematics import rot2, twist_transform
from coop_pin.estimation.planar.model import force_velocity_response
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.sim.integrators import rk4_step, solve_ivp_samples, time_grid

ESTIMATORS = ("ls", "gradient", "corrected", "thesis", "thesis-phi")
INTEGRATORS = ("rk4", "LSODA", "Radau")
DEFAULT_ESTIMATOR = "ls"
#: Least squares (information form) on the velocity regression: P(0), forgetting (1/s).
LS_P0, LS_FORGETTING = 1.0e6, 0.1
#: Normalized gradient on the velocity regression: gain on the (u, r) parameters.
GRADIENT_GAIN = 200.0


@dataclass(frozen=True)
class AdaptiveRun:
    """Record of one simulation; errors are estimate minus truth (``phi`` wrapped to (-pi, pi]).

    Attributes
    ----------
    t : (T,) s; r_hat, r_error : (T, N-1, 2) m, frame {1}; phi_hat, phi_error : (T, N-1) rad;
    forces : (T, N, 2) N, each in its own EE frame; object_pose : (T, 3) world (x, y, theta);
    ee_poses : (T, N, 3) world; estimator : str
    """

    t: np.ndarray
    r_hat: np.ndarray
    phi_hat: np.ndarray
    r_error: np.ndarray
    phi_error: np.ndarray
    forces: np.ndarray
    object_pose: np.ndarray
    ee_poses: np.ndarray
    estimator: str


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


class AdaptiveCooperation:
    """N end effectors rigidly holding an object in the plane, with biased grasp estimates.

    Parameters
    ----------
    r_true, r_hat0 : ndarray, shape (N-1, 2)
        Grasp of EE 2..N relative to EE 1 in frame {1}, true and initial estimate, m.
    phi_true, phi_hat0 : ndarray, shape (N-1,)
        Orientation of frame {j} relative to {1}, rad.
    compliance : ndarray, shape (3, 3) or (N, 3, 3)
        End-effector compliance C_i (4.43) in the EE frame, SPD.
    K_u, K_r : float or ndarray, shape (2(N-1), 2(N-1))
        Gains of the orientation (4.78) and displacement (4.59) laws, positive definite.
    """

    def __init__(self, r_true, phi_true, r_hat0, phi_hat0, compliance, K_u, K_r):
        r = np.asarray(r_true, dtype=float)
        if r.ndim != 2 or r.shape[1] != 2 or r.shape[0] < 1:
            raise InputError("r_true", r_true, "shape (N-1, 2) with N >= 2 end effectors, m")
        self.N = m = len(r) + 1
        self.r_true, self.r_hat0 = r, _shaped(r_hat0, (m - 1, 2), "r_hat0")
        self.phi_true = _shaped(phi_true, (m - 1,), "phi_true")
        self.phi_hat0 = _shaped(phi_hat0, (m - 1,), "phi_hat0")
        self.compliance = _compliance(compliance, m)
        self.K_u = gain_matrix(K_u, 2 * (m - 1), "K_u")
        self.K_r = gain_matrix(K_r, 2 * (m - 1), "K_r")
        self._phi_all = np.concatenate([[0.0], self.phi_true])
        self._rel = np.vstack([[0.0, 0.0], self.r_true])

    def make_estimator(self, estimator):
        """The estimator object for a name of :data:`ESTIMATORS` (objects pass through)."""
        if not isinstance(estimator, str):
            return estimator
        check.one_of("estimator", estimator, ESTIMATORS)
        n = 4 * (self.N - 1)
        if estimator == "ls":
            base = LeastSquaresEstimator(n, LS_P0, forgetting=LS_FORGETTING, information=True)
            return VelocityRegressionEstimator(self.N, base)
        if estimator == "gradient":
            return VelocityRegressionEstimator(self.N, GradientEstimator(n, GRADIENT_GAIN, normalized=True))
        if estimator in ("thesis", "corrected"):
            return ThesisEstimator(self.N, self.K_u, self.K_r, printed=estimator == "thesis")
        # "thesis-phi"; K_phi: the per-arm gain on u_1j's first entry
        return ThesisPhiEstimator(self.N, self.K_u[::2, ::2], self.K_r)

    def respond(self, pose, r_hat, phi_hat, twist_world) -> tuple:
        """Motion and local measurements at object pose ``(x, y, theta)`` for estimates.

        Returns ``(xdot_1 world (3,), PlanarMeasurement)``.
        """
        theta = pose[2] + self._phi_all
        T = twist_transform(theta)                      # EE frame -> world, (N, 3, 3)
        Tt = np.swapaxes(T, 1, 2)
        v_body = T[0, :2, :2].T @ twist_world[:2]
        xd_local = desired_ee_twists(v_body, twist_world[2], r_hat, phi_hat)
        p_rel = self._rel @ T[0, :2, :2].T
        resp = force_velocity_response(p_rel, T @ self.compliance @ Tt, np.einsum("iab,ib->ia", T, xd_local))
        local_h = np.einsum("iab,ib->ia", Tt, resp.h)
        local_v = np.einsum("iab,ib->ia", Tt, resp.xdot)
        meas = PlanarMeasurement(forces=local_h[:, :2], velocities=local_v[:, :2], omega=float(resp.xdot[0, 2]))
        return resp.xdot[0], meas

    def run(self, xdot_o_desired, duration: float, dt: float, adapt: bool = True,
            estimator=DEFAULT_ESTIMATOR, integrator: str = "LSODA", rtol: float = 1e-8,
            noise=None, seed: int = 0) -> AdaptiveRun:
        """Simulate from ``x_o = 0`` (4.85) over ``duration`` (s), recorded every ``dt`` (s).

        ``xdot_o_desired``: world-frame object twist (3,), constant, or a callable t -> (3,).
        ``adapt=False`` keeps the initial estimates. ``integrator="rk4"`` steps with ``dt``;
        ``"LSODA"``/``"Radau"`` (scipy ``solve_ivp``, relative tolerance ``rtol``) adapt the step,
        which the stiff force loop of (4.78) with the gains (4.89) needs (RK4 wants dt <= 0.1 ms).
        ``noise=(sigma_v, sigma_f)`` (m/s, N; RK4 only) adds white noise to the velocities and
        forces the estimator sees, sampled once per step (a sensor at 1/dt Hz); the record keeps
        the true forces. Both paths step with :mod:`coop_pin.sim.integrators`.

        Raises
        ------
        InputError
            ``name`` = ``"integrator"``, ``"xdot_o_desired"``, ``"dt"``, ``"duration"`` (unless
            ``0 < dt <= duration``), ``"noise"`` or ``"estimator"`` for a value not accepted.
        RuntimeError
            If ``solve_ivp`` fails.
        """
        check.one_of("integrator", integrator, INTEGRATORS)
        twist = _twist_fn(xdot_o_desired)
        t = time_grid(duration, dt)
        sigma = _noise(noise, integrator)
        est = self.make_estimator(estimator)
        name = estimator if isinstance(estimator, str) else type(estimator).__name__
        rec = _Recorder(len(t), self.N)
        rng, sample = np.random.default_rng(seed), {"v": 0.0, "f": 0.0}

        def rhs(tk, x, out=None):
            r_hat, phi_hat = est.estimates(x[3:])
            xdot1, meas = self.respond(x[:3], r_hat, phi_hat, twist(tk))
            if out is not None:
                rec.store(out, x[:3], r_hat, phi_hat, meas.forces)
                sample["v"], sample["f"] = (s * rng.standard_normal((self.N, 2)) for s in sigma)
            if not adapt:
                return np.concatenate([xdot1, np.zeros(len(x) - 3)])
            seen = replace(meas, velocities=meas.velocities + sample["v"], forces=meas.forces + sample["f"])
            return np.concatenate([xdot1, est.derivative(x[3:], seen)])

        x0 = np.concatenate([np.zeros(3), est.initial_state(self.r_hat0, self.phi_hat0)])
        if integrator == "rk4":
            X = _rk4(rhs, x0, t)
        else:
            X = solve_ivp_samples(rhs, x0, t, integrator, rtol, rtol * 1e-6)
        for k in ([len(t) - 1] if integrator == "rk4" else range(len(t))):   # RK4 recorded the others
            rhs(t[k], X[k], out=k)
        return rec.result(t, self, name)


def _rk4(rhs, x0, t) -> np.ndarray:
    """States at the times ``t`` by fixed-step RK4. The call ``rhs(t_k, x_k, out=k)`` that
    records sample k (and draws its noise) is the step's first stage: 4 evaluations a step."""
    X = np.empty((len(t), len(x0)))
    X[0] = x0
    for k in range(len(t) - 1):
        k1 = rhs(t[k], X[k], out=k)
        X[k + 1] = rk4_step(rhs, t[k], X[k], t[k + 1] - t[k], k1)
    return X


def _noise(noise, integrator) -> tuple:
    if noise is None:
        return (0.0, 0.0)
    sig = np.asarray(noise, dtype=float)
    if sig.shape != (2,) or not np.all(np.isfinite(sig)) or np.any(sig < 0) or integrator != "rk4":
        raise InputError("noise", noise, f"(sigma_v >= 0 m/s, sigma_f >= 0 N) with integrator='rk4' "
                                         f"(got integrator={integrator!r})")
    return float(sig[0]), float(sig[1])


class _Recorder:
    def __init__(self, T, N):
        self.pose, self.r_hat = np.empty((T, 3)), np.empty((T, N - 1, 2))
        self.phi_hat, self.forces = np.empty((T, N - 1)), np.empty((T, N, 2))

    def store(self, k, pose, r_hat, phi_hat, forces):
        self.pose[k], self.r_hat[k], self.phi_hat[k], self.forces[k] = pose, r_hat, phi_hat, forces

    def result(self, t, sim: AdaptiveCooperation, name: str) -> AdaptiveRun:
        th = self.pose[:, 2]
        rel = np.vstack([[0.0, 0.0], sim.r_true])
        ee_p = self.pose[:, None, :2] + np.einsum("tab,ib->tia", rot2(th), rel)
        ee_th = th[:, None] + np.concatenate([[0.0], sim.phi_true])[None]
        return AdaptiveRun(t=t, r_hat=self.r_hat, phi_hat=self.phi_hat,
                           r_error=self.r_hat - sim.r_true, phi_error=_wrap(self.phi_hat - sim.phi_true),
                           forces=self.forces, object_pose=self.pose,
                           ee_poses=np.concatenate([ee_p, ee_th[..., None]], axis=-1), estimator=name)


def _shaped(value, shape, name) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise InputError(name, value, f"a finite array of shape {shape}")
    return a


def _compliance(value, N) -> np.ndarray:
    C = np.asarray(value, dtype=float)
    C = np.broadcast_to(C, (N, 3, 3)).copy() if C.shape == (3, 3) else C
    ok = C.shape == (N, 3, 3) and np.all(np.isfinite(C)) and np.allclose(C, np.swapaxes(C, 1, 2))
    if not ok or np.linalg.eigvalsh(C).min() <= 0.0:
        raise InputError("compliance", value, f"symmetric positive definite, shape (3, 3) or ({N}, 3, 3)")
    return C


def _twist_fn(xdot_o_desired) -> Callable:
    if callable(xdot_o_desired):
        return lambda t: np.asarray(xdot_o_desired(t), dtype=float).reshape(3)
    a = np.asarray(xdot_o_desired, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError("xdot_o_desired", xdot_o_desired,
                         "a finite (3,) world twist [v_x, v_y, omega] (m/s, rad/s) or a callable t -> (3,)")
    return lambda t: a
