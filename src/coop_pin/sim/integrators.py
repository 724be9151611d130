"""The one home of time integration in coop_pin: every simulation steps with these functions.

Fixed step:

- :func:`rk4_step`: the classical Runge-Kutta method of order 4 on ``x_dot = f(t, x)``,
  Butcher tableau ``c = (0, 1/2, 1/2, 1)``, ``b = (1/6, 1/3, 1/3, 1/6)`` (Hairer, Norsett &
  Wanner, *Solving Ordinary Differential Equations I*, 2nd ed., sec. II.1, Table 1.2; Butcher,
  *Numerical Methods for ODEs*, sec. 235). An optional ``retract`` moves a state that is not a
  vector (a pose on SE(3)) along an increment; with ``dexpinv`` as well it is the
  Runge-Kutta-Munthe-Kaas method, of order 4 on the Lie group too (Munthe-Kaas, *High order
  Runge-Kutta methods on manifolds*, Appl. Numer. Math. 29, 1999; Hairer, Lubich & Wanner,
  *Geometric Numerical Integration*, 2nd ed., sec. IV.8.2).
- :func:`rk4_step_second_order`: the same method on ``q_dot = v``, ``v_dot = a(q, v)``, written
  on the pair ``(q, v)`` (no stacking) with one evaluation of ``a`` per stage; the first stage
  can be passed in (the Simulator evaluates it anyway to report the step's dynamics).
- :func:`semi_implicit_euler_step`: ``v+ = v + dt a(q, v)``, then ``q+ = q + dt v+``: the
  velocity is updated first, explicitly, and the position uses the *new* velocity. This is the
  symplectic Euler method (Hairer, Lubich & Wanner, *Geometric Numerical Integration*, 2nd ed.,
  sec. I.1.2 and Thm. VI.3.3), symplectic when ``a`` depends on ``q`` only; order 1.

Adaptive: :func:`solve_ivp_step` and :func:`solve_ivp_samples` run scipy's ``solve_ivp``
(RK45 by default; LSODA or Radau for stiff problems) and refuse a failed solve.

Inputs such as joint torques are held constant over a step (zero-order hold) by every caller:
the right-hand sides close over them. :func:`time_grid` is the one check of ``dt`` and
``duration`` and the one sampling grid ``t_k = k dt``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from coop_pin.model.errors import InputError


def _add(x, dx):
    return x + dx


def rk4_step(f: Callable, t: float, x, dt: float, k1=None, retract: Callable = _add,
             dexpinv: Callable | None = None):
    """One classical RK4 step of ``x_dot = f(t, x)``: order 4, four evaluations of ``f``.

    Parameters
    ----------
    f : callable ``f(t, x) -> ndarray, shape (n,)``
        Right-hand side: the rate of ``x`` in the coordinates ``retract`` uses.
    t : float
        Time at the start of the step, s.
    x : ndarray, shape (n,), or any state ``retract`` accepts
    dt : float
        Step, s.
    k1 : ndarray, shape (n,), optional
        ``f(t, x)`` if the caller has it already (saves one evaluation).
    retract : callable ``retract(x, dx) -> state``, optional
        The state moved by the increment ``dx`` (shape (n,)); default ``x + dx``. On a Lie group
        e.g. ``exp(dx) x``: every stage and the update then start from ``x``. Without
        ``dexpinv`` the stages' rates are used as rates of ``dx`` (order 4 only in the
        vector-space components; 2 on a group whose rotation axis turns).
    dexpinv : callable ``dexpinv(dx, k) -> ndarray, shape (n,)``, optional
        The rate of the increment coordinates ``dx`` when the state ``retract(x, dx)`` moves at
        ``k`` (on SO(3) in world axes :func:`coop_pin.model.spatial.dexp3_inverse`): each stage
        rate becomes ``dexpinv(dx_i, f(t_i, retract(x, dx_i)))``, the
        Runge-Kutta-Munthe-Kaas step, of order 4 on the group. The first stage is at ``dx = 0``,
        where ``dexpinv`` is the identity, so ``k1`` is taken as it is.

    Returns
    -------
    state
        ``retract(x, dt/6 (k1 + 2 k2 + 2 k3 + k4))``.
    """
    def stage(tau, dx):
        k = f(tau, retract(x, dx))
        return k if dexpinv is None else dexpinv(dx, k)

    k1 = f(t, x) if k1 is None else k1
    k2 = stage(t + dt / 2, dt / 2 * k1)
    k3 = stage(t + dt / 2, dt / 2 * k2)
    k4 = stage(t + dt, dt * k3)
    return retract(x, dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))


def rk4_step_second_order(accel: Callable, q: np.ndarray, v: np.ndarray, dt: float, a1=None):
    """One classical RK4 step of ``q_dot = v``, ``v_dot = accel(q, v)``: :func:`rk4_step` on the
    state ``(q, v)``, written on the pair; four evaluations of ``accel`` (three with ``a1``).

    Parameters
    ----------
    accel : callable ``accel(q, v) -> ndarray, shape (n,)``
        Acceleration with the inputs of the step held (it does not see the time).
    q, v : ndarray, shape (n,)
        Positions and velocities at the start (rad or m, rad/s or m/s).
    dt : float
        Step, s.
    a1 : ndarray, shape (n,), optional
        ``accel(q, v)`` if the caller has it already.

    Returns
    -------
    q_next, v_next : ndarray, shape (n,)
    """
    k1q, k1v = v, accel(q, v) if a1 is None else a1
    k2q = v + 0.5 * dt * k1v
    k2v = accel(q + 0.5 * dt * k1q, k2q)
    k3q = v + 0.5 * dt * k2v
    k3v = accel(q + 0.5 * dt * k2q, k3q)
    k4q = v + dt * k3v
    k4v = accel(q + dt * k3q, k4q)
    return q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q), v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)


def semi_implicit_euler_step(accel: Callable, q: np.ndarray, v: np.ndarray, dt: float, a1=None):
    """One semi-implicit (symplectic) Euler step: ``v+ = v + dt accel(q, v)``, ``q+ = q + dt v+``.

    Order 1; one evaluation of ``accel`` (none with ``a1``). Parameters as
    :func:`rk4_step_second_order`.

    Returns
    -------
    q_next, v_next : ndarray, shape (n,)
    """
    v_next = v + dt * (accel(q, v) if a1 is None else a1)
    return q + dt * v_next, v_next


def solve_ivp_step(f: Callable, t: float, x: np.ndarray, dt: float, method: str = "RK45",
                   rtol: float = 1e-10, atol: float = 1e-12) -> np.ndarray:
    """``x(t + dt)`` of ``x_dot = f(t, x)`` by scipy's adaptive ``solve_ivp``: its own last step,
    no interpolation.

    Parameters
    ----------
    f : callable ``f(t, x) -> ndarray, shape (n,)``
    t : float
        Start time, s.
    x : ndarray, shape (n,)
    dt : float
        Interval, s.
    method : str
        A ``solve_ivp`` method: ``"RK45"`` (Dormand-Prince 5(4)), ``"LSODA"``, ``"Radau"``, ...
    rtol, atol : float
        Its relative and absolute tolerances.

    Raises
    ------
    RuntimeError
        If ``solve_ivp`` does not reach ``t + dt``.
    """
    return _solve_ivp(f, (t, t + dt), x, method, rtol, atol, None)[:, -1]


def solve_ivp_samples(f: Callable, x0: np.ndarray, t: np.ndarray, method: str = "RK45",
                      rtol: float = 1e-10, atol: float = 1e-12) -> np.ndarray:
    """States at the times ``t`` (increasing, ``t[0]`` the start) by scipy's adaptive ``solve_ivp``
    (dense output between its steps); as :func:`solve_ivp_step` otherwise.

    Returns
    -------
    ndarray, shape (len(t), n)
    """
    return _solve_ivp(f, (t[0], t[-1]), x0, method, rtol, atol, t).T


def _solve_ivp(f, span, x0, method, rtol, atol, t_eval) -> np.ndarray:
    from scipy.integrate import solve_ivp  # 0.17 s to import: only when an adaptive path runs

    sol = solve_ivp(f, span, x0, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success or (t_eval is not None and sol.y.shape[1] != len(t_eval)):
        raise RuntimeError(f"solve_ivp ({method}) failed at t = {sol.t[-1]:.4f} s: {sol.message}")
    return sol.y


def time_grid(duration: float, dt: float) -> np.ndarray:
    """Sample times ``t_k = k dt``, ``k = 0 .. round(duration / dt)``, s.

    Raises
    ------
    InputError
        ``name="dt"`` unless ``dt`` is a finite number > 0; ``name="duration"`` unless
        ``duration`` is a finite number >= ``dt``.
    """
    dt = check_dt(dt)
    try:
        ok = np.isfinite(duration) and duration >= dt
    except TypeError:
        ok = False
    if not ok:
        raise InputError("duration", duration, f"a finite number >= dt = {dt} s")
    return np.arange(int(round(duration / dt)) + 1) * dt


def check_dt(dt) -> float:
    """``dt`` as a float; :class:`InputError` (``name="dt"``) unless it is a finite number > 0 s."""
    try:
        value = float(dt)
    except (TypeError, ValueError):
        raise InputError("dt", dt, "a finite number > 0 s") from None
    if not (math.isfinite(value) and value > 0):      # math, not numpy: a numpy ufunc on a float costs ~1 us per step
        raise InputError("dt", dt, "a finite number > 0 s")
    return value
