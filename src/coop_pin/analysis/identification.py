"""Grey-box identification of the apparent object impedance, as in Section 3.4.1: the scalar
models (3.53) (translation) and (3.56) (rotation about one axis) and the decoupled (3.83) with
the structure of (3.59), fitted by output-error least squares (scipy) on sampled wrench/pose
records. Like Matlab's ``greyest`` it simulates the continuous model, discretized exactly for
a zero-order-hold input, and minimizes the simulated output error.

Signals are sampled uniformly; the record starts at rest in the equilibrium. Wrenches are
``[f; t]`` (N, N m) about the object COM, pose errors ``[dp; dtheta]`` (m, rad), world axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import least_squares
from scipy.signal import butter, lfilter, savgol_filter, sosfilt, sosfiltfilt

from coop_pin.analysis.apparent import ApparentDynamics
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError

MIN_SAMPLES = 10  # shortest record fitted
UNIFORM_RTOL = 1e-9  # sample steps may differ by this fraction of their mean
FD_STEP = 1e-6  # relative Jacobian step on log-parameters; the default (1e-8) is lost in round-off at kHz rates
MASS_STARTS = np.log([1.0, 10.0, 100.0])  # multi-start factors on the equation-error mass (noise biases it low)


@dataclass(frozen=True)
class SecondOrderFit:
    """``mass * y_dd + damping * y_d + stiffness * y = u`` fitted to one or more channels.

    Attributes
    ----------
    mass, damping, stiffness : float
        kg, N s/m, N/m (or kg m^2, N m s/rad, N m/rad for rotations).
    mse : float
        Mean squared output error ``mean |y_hat - y|^2`` (m^2 or rad^2), as in 3.4.1.
    """

    mass: float
    damping: float
    stiffness: float
    mse: float

    def response(self, u, dt: float) -> np.ndarray:
        """Model output for ZOH inputs u (T,) or (T, C) sampled every dt s, from rest."""
        u = np.asarray(u, dtype=float)
        return _simulate(np.log([self.mass, self.damping, self.stiffness]), u, dt)


@dataclass(frozen=True)
class ImpedanceFit:
    """(3.83) with the structure of (3.59): ``M = diag(m I, J_x, J_y, J_z)`` etc.

    Attributes
    ----------
    dynamics : ApparentDynamics
        Identified diagonal M, D, K (6, 6).
    translation : SecondOrderFit
        The shared translational (m, d, k), fitted on the three force/position channels.
    rotation : tuple of SecondOrderFit
        Per object axis x, y, z.
    """

    dynamics: ApparentDynamics
    translation: SecondOrderFit
    rotation: tuple


def _dt(t) -> float:
    """The sample step (s) of uniform, increasing times ``t`` (T,), T >= :data:`MIN_SAMPLES`."""
    t = check.array("t", t, (None,))
    expected = f"at least {MIN_SAMPLES} uniformly spaced, increasing sample times (s)"
    if len(t) < MIN_SAMPLES:
        raise InputError("t", t, expected)
    steps = np.diff(t)
    if steps.min() <= 0 or steps.max() - steps.min() > UNIFORM_RTOL * steps.mean():
        raise InputError("t", t, expected)
    return float(steps.mean())


def _simulate(theta: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """Response of ``1 / (m s^2 + d s + k)`` to ZOH inputs u (T, C), from rest; theta = log(m, d, k)."""
    m, d, k = np.exp(np.clip(theta, -40.0, 40.0))
    aug = np.zeros((3, 3))
    aug[0, 1], aug[1, :] = 1.0, [-k / m, -d / m, 1.0 / m]     # [[A, B], [0, 0]], state (y, y_d)
    E = expm(aug * dt)
    Ad, Bd = E[:2, :2], E[:2, 2]
    # y = [1 0] (zI - Ad)^-1 Bd u: numerator Bd_0 z + (Ad_01 Bd_1 - Ad_11 Bd_0), denominator det(zI - Ad)
    num = [0.0, Bd[0], Ad[0, 1] * Bd[1] - Ad[1, 1] * Bd[0]]
    den = [1.0, -np.trace(Ad), np.linalg.det(Ad)]
    return lfilter(num, den, u, axis=0)


def _initial_guess(u: np.ndarray, y: np.ndarray, dt: float) -> np.ndarray:
    """Equation-error estimate of log(m, d, k): least squares on ``m y_dd + d y_d + k y = u``
    after the same zero-phase low-pass (fs/50) on u and y, derivatives by central differences."""
    sos = butter(2, 0.02 / dt, fs=1.0 / dt, output="sos")
    uf, yf = sosfiltfilt(sos, u, axis=0), sosfiltfilt(sos, y, axis=0)
    yd = np.gradient(yf, dt, axis=0)
    A = np.stack([np.gradient(yd, dt, axis=0).ravel(), yd.ravel(), yf.ravel()], axis=1)
    theta = np.abs(np.linalg.lstsq(A, uf.ravel(), rcond=None)[0])
    return np.log(np.maximum(theta, 1e-3 * theta.max()))


def fit_second_order(t, u, y, guess=None) -> SecondOrderFit:
    """Output-error fit of ``m y_dd + d y_d + k y = u``, (3.53) / (3.56).

    Parameters
    ----------
    t : ndarray, shape (T,)
        Uniform sample times, s.
    u : ndarray, shape (T,) or (T, C)
        Input force (torque) held over each sample interval; C channels share (m, d, k).
    y : ndarray, same shape as u
        Measured displacement (rotation) at the sample times, from rest.
    guess : tuple of 3 floats, optional
        Start values (m, d, k); default: the best of an equation-error estimate and the same
        with the mass scaled by 10 and 100 (measurement noise biases it low).
    """
    dt = _dt(t)
    u2 = check.array("u", u, (len(t),) + np.shape(u)[1:]).reshape(len(t), -1)
    y2 = check.array("y", y, u2.shape if np.ndim(y) == 2 else (len(t),)).reshape(len(t), -1)
    theta0 = _initial_guess(u2, y2, dt) if guess is None else np.log(check.positive("guess", guess, 3))
    scale = np.sqrt(np.mean(y2**2)) + 1e-300
    starts = [theta0] if guess is not None else [theta0 + np.array([s, 0.0, 0.0]) for s in MASS_STARTS]
    res = min((least_squares(lambda th: ((_simulate(th, u2, dt) - y2) / scale).ravel(), th0,
                             method="lm", xtol=1e-12, ftol=1e-12, diff_step=FD_STEP) for th0 in starts),
              key=lambda r: r.cost)
    m, d, k = np.exp(res.x)
    return SecondOrderFit(m, d, k, float(np.mean((_simulate(res.x, u2, dt) - y2) ** 2)))


def fit_object_impedance(t, wrench, pose_error) -> ImpedanceFit:
    """Fit (3.83) with the decoupled structure of (3.59) to a 6-D record.

    Parameters
    ----------
    t : ndarray, shape (T,)
    wrench : ndarray, shape (T, 6)
        Disturbance ``h_tilde_o`` (object axes aligned with world axes), N and N m.
    pose_error : ndarray, shape (T, 6)
        ``[dp; dtheta]``, m and rad.
    """
    wrench = check.array("wrench", wrench, (len(t), 6))
    pose_error = check.array("pose_error", pose_error, (len(t), 6))
    tr = fit_second_order(t, wrench[:, :3], pose_error[:, :3])
    rot = tuple(fit_second_order(t, wrench[:, 3 + a], pose_error[:, 3 + a]) for a in range(3))
    dyn = ApparentDynamics(*(np.diag([getattr(tr, f)] * 3 + [getattr(r, f) for r in rot])
                             for f in ("mass", "damping", "stiffness")))
    return ImpedanceFit(dyn, tr, rot)


def _symmetric_basis(n: int = 6) -> np.ndarray:
    """The n(n+1)/2 symmetric unit matrices E_ab = e_a e_b^T + e_b e_a^T (a < b), E_aa."""
    basis = []
    for a in range(n):
        for b in range(a, n):
            E = np.zeros((n, n))
            E[a, b] = E[b, a] = 1.0
            basis.append(E)
    return np.array(basis)


def fit_coupled_impedance(t, wrench, pose_error, window: int = 7, zoh: bool = True) -> ApparentDynamics:
    """Equation-error fit of the fully coupled (3.83) with symmetric 6 x 6 M, D and K.

    Solves ``M xdd_k + D xd_k + K dx_k = h_k`` over all samples by linear least squares in
    the 3 x 21 independent entries, with ``xd`` and ``xdd`` from a Savitzky-Golay filter
    (cubic, ``window`` samples) of the measured pose error. With ``zoh`` the wrench sample k
    is held over [t_k, t_k+1), and the wrench at t_k is taken as the mean of the values held
    before and after it. Unlike
    :func:`fit_object_impedance` it captures the translation-rotation coupling of
    asymmetric grasps (Theorem 5); it is biased by measurement noise.

    Parameters
    ----------
    t : ndarray, shape (T,)
    wrench, pose_error : ndarray, shape (T, 6)
    window : int
        Odd Savitzky-Golay window length (samples).
    zoh : bool
        Whether the wrench samples are held (as in :func:`simulate_task_space`).
    """
    dt = _dt(t)
    h = check.array("wrench", wrench, (len(t), 6)).copy()
    if zoh:
        h[1:] = 0.5 * (h[1:] + h[:-1])
    x = check.array("pose_error", pose_error, (len(t), 6))
    xd, xdd = (savgol_filter(x, window, 3, deriv=k, delta=dt, axis=0) for k in (1, 2))
    E = _symmetric_basis()
    cols = [np.einsum("bij,kj->kib", E, sig) for sig in (xdd, xd, x)]  # (T, 6, 21) each
    A = np.concatenate(cols, axis=2).reshape(-1, 3 * len(E))
    theta = np.linalg.lstsq(A, h.ravel(), rcond=None)[0]
    M, D, K = (np.einsum("b,bij->ij", theta[i * len(E):(i + 1) * len(E)], E) for i in range(3))
    return ApparentDynamics(M, D, K)


def push_disturbance(duration: float, dt: float, force: float, torque: float, seed: int,
                     cutoff_hz: float = 3.0, axes=range(6)) -> np.ndarray:
    """A recorded-push-like disturbance: low-pass filtered white noise, shape (T, 6).

    Each selected axis gets independent Gaussian noise through a 4th-order Butterworth
    low-pass at ``cutoff_hz`` (a hand pushing the handle), scaled to standard deviation
    ``force`` (N) on translations and ``torque`` (N m) on rotations; it fades in and out over
    0.5 s so the record starts and ends at rest.
    """
    n = int(round(duration / dt)) + 1
    rng = np.random.default_rng(seed)
    sos = butter(4, cutoff_hz, fs=1.0 / dt, output="sos")
    w = sosfilt(sos, rng.normal(size=(n, 6)), axis=0)
    w /= w.std(axis=0)
    w *= np.array([force] * 3 + [torque] * 3)
    fade = np.clip(np.minimum(np.arange(n), n - 1 - np.arange(n)) * dt / 0.5, 0.0, 1.0)
    mask = np.isin(np.arange(6), list(axes))
    return w * fade[:, None] * mask
