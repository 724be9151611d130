"""Desired object trajectories x_o^d(t) for the cooperative controllers (section 3.3).

A task moves the object frame {o} from its initial placement ``wMo0`` by a translation
``delta`` (world axes, m) and a rotation by ``angle`` (rad) about a fixed world axis through
the object's COM, along the quintic time law

    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,  tau = t / T,

which starts and ends at rest with zero acceleration (so the desired object wrench (2.25)
is continuous). After ``T`` the object is held still. Twists are ``[p_dot; w]`` and
accelerations ``[p_dd; w_dot]`` at the COM in world axes (docs/conventions.md).

Named tasks (:data:`TASKS`):

- ``lift``: lift 0.2 m while rotating 30 degrees about the world y axis (the dual-Panda
  beam's long axis) in 3 s;
- ``rotate``: rotate 30 degrees about the world z axis in 3 s at constant height (the
  counter-clockwise rotation of Example 8);
- ``hold``: keep the initial placement (gravity compensation only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from coop_pin.model import checks as check
from coop_pin.model.errors import InputError, UnreachableGraspError, UnreachableTaskError

IK_TOL = 1e-8  # closure residual (m, rad) the reachability check asks of inverse kinematics


class ObjectSetpoint(NamedTuple):
    """Desired object state at one instant (an immutable record, like the signals of
    :mod:`coop_pin.control.signals`).

    Attributes
    ----------
    t : float
        Time, s.
    pose : pinocchio.SE3
        ``wMo^d``, object frame in the world.
    twist : ndarray, shape (6,)
        ``[p_dot; w]`` at the COM, world axes, m/s and rad/s.
    acceleration : ndarray, shape (6,)
        ``[p_dd; w_dot]`` at the COM, world axes (classical), m/s^2 and rad/s^2.
    """

    t: float
    pose: pin.SE3
    twist: np.ndarray
    acceleration: np.ndarray


def quintic(t: float, T: float) -> tuple[float, float, float]:
    """Quintic rest-to-rest time law s(t), s'(t), s''(t) on [0, T], clamped outside."""
    return QuinticLaw(T)(t)


class QuinticLaw:
    """The quintic rest-to-rest law of :func:`quintic` on ``[0, T]`` with its constants
    ``1/T``, ``30/T``, ``60/T^2`` computed once, for evaluation every control period:
    ``s = u^3 (10 - 15 u + 6 u^2)``, ``s' = 30 u^2 (1 - u)^2 / T``,
    ``s'' = 60 u (1 - u) (1 - 2 u) / T^2`` at ``u = t / T`` (1/s, 1/s^2); ``(0, 0, 0)`` for
    ``t <= 0`` and ``(1, 0, 0)`` for ``t >= T``.
    """

    __slots__ = ("T", "_inv_T", "_c1", "_c2")

    def __init__(self, T: float):
        self.T, self._inv_T, self._c1, self._c2 = T, 1.0 / T, 30.0 / T, 60.0 / T**2

    def __call__(self, t: float) -> tuple[float, float, float]:
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= self.T:
            return 1.0, 0.0, 0.0
        u = t * self._inv_T
        w = 1.0 - u
        return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u), self._c1 * u * u * w * w, self._c2 * u * w * (1.0 - 2.0 * u)


@dataclass(frozen=True)
class ObjectTask:
    """Translation ``delta`` plus rotation ``angle`` about world ``axis`` in ``T`` seconds.

    Attributes
    ----------
    name : str
    wMo0 : pinocchio.SE3
        Initial object placement (the trajectory starts there, at rest).
    delta : ndarray, shape (3,)
        Total COM displacement, world axes, m.
    angle : float
        Total rotation, rad, about ``axis`` (right-hand rule).
    axis : ndarray, shape (3,)
        Unit rotation axis, world axes.
    T : float
        Motion duration, s.
    """

    name: str
    wMo0: pin.SE3
    delta: np.ndarray
    angle: float
    axis: np.ndarray
    T: float

    def __call__(self, t: float) -> ObjectSetpoint:
        """The desired object placement, twist and acceleration at time ``t`` (s).

        Before 0 and after ``T`` the setpoint is constant: it is evaluated once and handed out
        as fresh copies (a caller may change what it gets)."""
        law, basis, rest0, restT = self._start
        if 0.0 < t < law.T:
            return self._moving(float(t), *law(t), basis)
        pose, twist, acc = restT if t > 0.0 else rest0
        return ObjectSetpoint(float(t), pose.copy(), twist.copy(), acc.copy())

    def _moving(self, t: float, s: float, ds: float, dds: float, basis: np.ndarray) -> ObjectSetpoint:
        """The setpoint at ``s(t)``, ``s'(t)``, ``s''(t)`` in one product
        ``y = [1, sin th, 1 - cos th, s, s', s''] B`` (``th = s angle``, ``B`` of :meth:`_start`):
        Rodrigues' ``wRo = (I + sin th S(a) + (1 - cos th) S(a)^2) R_o(0)`` (= ``exp3(a th) R_o(0)``),
        ``p_o = p_o(0) + s delta``, twist ``s' [delta; angle a]``, acceleration ``s'' [delta; angle a]``."""
        th = s * self.angle
        y = np.array((1.0, math.sin(th), 1.0 - math.cos(th), s, ds, dds)).dot(basis)
        pose = self.wMo0.copy()             # filled in place: cheaper than pin.SE3(R, p) (overload resolution)
        pose.rotation = y[:9].reshape(3, 3)
        pose.translation = y[9:12]
        return ObjectSetpoint(t, pose, y[12:18], y[18:])

    @cached_property
    def _start(self):
        """``(QuinticLaw(T), B, rest0, restT)``: the per-call constants of :meth:`__call__`.

        ``B`` (6, 24) maps ``[1, sin th, 1 - cos th, s, s', s'']`` to ``[wRo (row-major), p_o,
        twist, acceleration]``; ``rest0``, ``restT`` are the (pose, twist, acceleration) at rest
        before 0 (s = 0) and after T (s = 1)."""
        R0, S = self.wMo0.rotation, pin.skew(self.axis)
        B = np.zeros((6, 24))
        B[0, :9], B[0, 9:12] = R0.ravel(), self.wMo0.translation
        B[1, :9], B[2, :9] = (S @ R0).ravel(), (S @ S @ R0).ravel()
        B[3, 9:12] = self.delta
        B[4, 12:18] = B[5, 18:] = np.concatenate([self.delta, self.angle * self.axis])
        rests = [self._moving(0.0, s, 0.0, 0.0, B) for s in (0.0, 1.0)]
        return (QuinticLaw(self.T), B) + tuple((sp.pose, sp.twist, sp.acceleration) for sp in rests)


TASKS = {
    "lift": dict(delta=(0.0, 0.0, 0.2), angle=np.deg2rad(30.0), axis=(0.0, 1.0, 0.0), T=3.0),
    "rotate": dict(delta=(0.0, 0.0, 0.0), angle=np.deg2rad(30.0), axis=(0.0, 0.0, 1.0), T=3.0),
    "hold": dict(delta=(0.0, 0.0, 0.0), angle=0.0, axis=(0.0, 0.0, 1.0), T=1.0),
}


@dataclass(frozen=True)
class OscillationTask:
    """Rotation ``wRo^d(t) = exp(S(e_x) alpha(t)) exp(S(e_y) beta(t)) R_o(0)`` about the world x
    and y axes through the COM (which stays at ``wMo0``'s position), with
    ``alpha = a_1 sin^2(pi f_1 t)``, ``beta = a_2 sin^2(pi f_2 t)``: it starts at rest at ``wMo0``.

    With ``a_2 = 0`` the axis is fixed (``omega_dot in Im(omega)``: Propositions 2/3 fail);
    with both amplitudes non-zero and ``f_1 != f_2`` the motion excites (4.15)/(4.23).
    Twist and acceleration at the COM in world axes:
    ``omega = e_x alpha_dot + R_x e_y beta_dot``,
    ``omega_dot = e_x alpha_dd + R_x e_y beta_dd + alpha_dot beta_dot e_x x (R_x e_y)``.

    Attributes
    ----------
    name : str
    wMo0 : pinocchio.SE3
    amplitude : ndarray, shape (2,)
        ``(a_1, a_2)``, rad.
    frequency : ndarray, shape (2,)
        ``(f_1, f_2)``, Hz.
    T : float
        Length of the run the task is meant for (reachability is checked over ``[0, T]``), s.
    """

    name: str
    wMo0: pin.SE3
    amplitude: np.ndarray
    frequency: np.ndarray
    T: float

    def __call__(self, t: float) -> ObjectSetpoint:
        """The desired object placement, twist and acceleration at time ``t`` (s)."""
        w = 2.0 * np.pi * self.frequency * t
        ang = self.amplitude * np.sin(0.5 * w) ** 2                                # alpha, beta
        rate = self.amplitude * np.pi * self.frequency * np.sin(w)
        acc = 2.0 * self.amplitude * (np.pi * self.frequency) ** 2 * np.cos(w)
        ex, ey = np.eye(3)[0], np.eye(3)[1]
        Rx = pin.exp3(ex * ang[0])
        y = Rx @ ey
        omega = ex * rate[0] + y * rate[1]
        omega_dot = ex * acc[0] + y * acc[1] + rate[0] * rate[1] * np.array([0.0, -y[2], y[1]])   # e_x x y
        pose = pin.SE3(Rx @ pin.exp3(ey * ang[1]) @ self.wMo0.rotation, self.wMo0.translation.copy())
        return ObjectSetpoint(float(t), pose, np.r_[np.zeros(3), omega], np.r_[np.zeros(3), omega_dot])


#: oscillations: ``wobble`` excites (two axes, incommensurate rates), ``swing`` keeps one axis
OSCILLATIONS = {
    "wobble": dict(amplitude=(0.15, 0.15), frequency=(0.5, 0.8)),
    "swing": dict(amplitude=(0.2, 0.0), frequency=(0.5, 0.0)),
}


def make_oscillation(name: str, wMo0: pin.SE3, T: float) -> OscillationTask:
    """The named :data:`OSCILLATIONS` task at ``wMo0`` for a run of ``T`` s.

    Raises
    ------
    InputError
        ``name`` ``"name"`` for an unknown oscillation, ``"T"`` for a bad duration.
    """
    check.one_of("name", name, sorted(OSCILLATIONS))
    p = OSCILLATIONS[name]
    return OscillationTask(name, pin.SE3(wMo0), np.array(p["amplitude"], float), np.array(p["frequency"], float),
                           check.positive_number("T", T, "s"))


def make_task(name: str, wMo0: pin.SE3, **overrides) -> ObjectTask:
    """The named task of :data:`TASKS` starting at ``wMo0``; keyword arguments override its
    ``delta``, ``angle``, ``axis`` or ``T``.

    Raises
    ------
    InputError
        ``name`` ``"name"`` for an unknown task, ``"T"`` for a duration that is not a finite
        number > 0 s, ``"axis"`` for an axis that is not a non-zero finite 3-vector.
    """
    check.one_of("name", name, sorted(TASKS))
    params = {**TASKS[name], **{k: v for k, v in overrides.items() if v is not None}}
    T = check.positive_number("T", params["T"], "s")
    axis = check.array("axis", params["axis"], (3,))
    if not np.linalg.norm(axis) > 0:
        raise InputError("axis", params["axis"], "a non-zero finite 3-vector (world axes)")
    return ObjectTask(name, pin.SE3(wMo0), np.asarray(params["delta"], dtype=float), float(params["angle"]),
                      axis / np.linalg.norm(axis), T)


def check_reachable(system, task: ObjectTask, samples: int = 16, min_sigma: float = 0.02) -> list:
    """Close the chain along the task before simulating it; raise if any sample is unreachable.

    Runs inverse kinematics (:meth:`CooperativeSystem.close_chain`) at ``samples`` instants of
    ``[0, T]``, each from the previous solution, and requires every arm's sigma_min(J) to stay
    above ``min_sigma`` (a stretched or folded arm cannot track the motion).

    Returns
    -------
    list of list of ndarray
        The joint configurations at the samples (a feasible path), per sample and arm.

    Raises
    ------
    UnreachableTaskError
        With the time ``t``, the object ``position`` and the arm: its IK ``residual`` (it
        cannot reach its grasp) or its ``sigma_min`` below ``tol = min_sigma``.
    """
    q, path = system.q0, []
    for t in np.linspace(0.0, task.T, samples):
        wMo = task(t).pose
        try:
            q = system.close_chain(q, wMo, tol=IK_TOL)
        except UnreachableGraspError as e:
            raise UnreachableTaskError(task.name, t, wMo.translation, e.index, e.arm, e.tol, residual=e.residual) from e
        for i, (arm, qi) in enumerate(zip(system.arms, q)):
            smin = arm.sigma_min(qi)
            if smin < min_sigma:
                raise UnreachableTaskError(task.name, t, wMo.translation, i, arm.name, min_sigma, sigma_min=smin)
        path.append(q)
    return path
