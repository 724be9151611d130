"""Crocoddyl's differential action model of the closed chain: Gauss' dynamics (2.47) of the
stacked arms and a sum of the cost terms of :mod:`coop_pin.optimal.costs`.

State ``x = [q_1; ...; q_N; v_1; ...; v_N]`` (a ``crocoddyl.StateVector``: every shipped arm
has ``nq == nv``), control ``u = [tau_1; ...; tau_N]`` (N m), ``xout = ddq``. The URDF torque
limits are the control bounds (box-FDDP). Derivatives: ``Fx = [ddq_dq, ddq_dv]``,
``Fu = ddq_dtau`` from :func:`coop_pin.optimal.derivatives.dynamics_derivatives`; the cost's
gradient is exact and its Hessian the Gauss-Newton ``R^T A'' R`` of every term.

Where ``coop_pin.kernels.compiled("planner_knot")``, ``calc`` and ``calcDiff`` are one call each
of the compiled knot (``GaussKernel.knot``, src/cpp/coop_pin/planner_knot.cpp), which computes
what the terms of :mod:`coop_pin.optimal.costs` compute (and Regularity's ``d sigma_min / dq``
analytically where they take central differences) and writes Crocoddyl's arrays in place; a knot
the kernel leaves undecided (an arm that needs the exact regularity test, a failed solve) runs the
Python terms, which stay the reference and the tests' oracle.
"""

from __future__ import annotations

import threading

import crocoddyl
import numpy as np

from coop_pin import kernels
from coop_pin.dynamics.compiled import kernel_for
from coop_pin.dynamics.stack import stack_for
from coop_pin.model.errors import CoopPinError, InputError
from coop_pin.optimal.knot import Knot, arm_columns
from coop_pin.optimal.standing import internal_free_static_torques


class ClosedChainActionModel(crocoddyl.DifferentialActionModelAbstract):
    """The closed chain with ``costs`` (a list of :class:`~coop_pin.optimal.costs.CostTerm`).

    Parameters
    ----------
    system : CooperativeSystem
    costs : list of CostTerm
    baumgarte : (alpha, beta) or None
        Closure stabilization of the dynamics (1/s, 1/s^2), as in ``constrained_dynamics``.
    terminal : bool
        A terminal model: no dynamics, the costs read only ``x``.
    """

    def __init__(self, system, costs, baumgarte=None, terminal=False):
        if any(arm.nq != arm.nv for arm in system.arms):
            raise InputError("system", [arm.name for arm in system.arms], "arms with nq == nv (revolute joints)")
        nv = sum(arm.nv for arm in system.arms)
        crocoddyl.DifferentialActionModelAbstract.__init__(self, crocoddyl.StateVector(2 * nv), nv,
                                                           sum(c.nr for c in costs))
        self.system, self.costs, self.baumgarte, self.terminal = system, list(costs), baumgarte, terminal
        limit = np.concatenate([arm.effort_limit for arm in system.arms])
        self.u_lb, self.u_ub = -limit, limit
        self.cols = arm_columns(system)
        self.knot_costs = None                    # the compiled knot's terms, made on its first call
        self.no_control = np.zeros(nv)            # the u of a terminal knot's compiled call

    def createData(self):
        return ClosedChainActionData(self)

    def calc(self, data, x, u=None):
        """Dynamics and cost at ``(x, u)``. A state the dynamics refuse (an arm at a singular pose)
        (``SingularPoseError``) gives ``nan``: an exception must not cross Crocoddyl's C++ (it would end the process),
        and the solver rejects a step whose cost is not finite. A non-finite ``x`` or ``u`` (a
        Runge-Kutta stage after a failed one) gives ``nan`` too."""
        if kernels.compiled("planner_knot") and self._compiled_knot(data, x, u, False):
            return
        try:
            if not _finite(x, u):
                raise InputError("(x, u)", "non-finite entries", "finite values")
            self._calc(data, x, u)
        except (CoopPinError, np.linalg.LinAlgError) as e:
            data.error, data.knot = e, None
            data.xout[:], data.cost = np.nan, np.nan

    def _compiled_knot(self, data, x, u, derivatives: bool) -> bool:
        """One call of the compiled knot at ``(x, u)``, writing ``data``'s arrays (with
        ``derivatives`` the dynamics' and the cost's derivatives too); False where it leaves the
        knot to the reference (it then wrote nothing)."""
        kernel, buffers = data.compiled_knot(self)
        cost = kernel.knot(self.knot_costs, buffers, x, self.no_control if u is None else u, derivatives)
        if cost != cost:                          # NaN: the reference decides
            return False
        data.cost = cost
        data.knot = data.error = None
        return True

    def compiled_costs(self, kernel):
        """The ``KnotCosts`` of this model's terms for the compiled knot, made by ``kernel`` (which
        checks every term's sizes once)."""
        terms, none = self.costs, np.zeros(0)
        barriers = [getattr(t.activation, "bounds", None) for t in terms]    # None: a weighted quadratic
        lower = [none if b is None else np.asarray(b.lb, float) for b in barriers]
        upper = [none if b is None else np.asarray(b.ub, float) for b in barriers]
        alpha, beta = (0.0, 0.0) if self.baumgarte is None else self.baumgarte
        return kernel.knot_costs([t.name for t in terms], np.array([t.weight for t in terms], float),
                                 [np.asarray(t.activation.weights, float) for t in terms], lower, upper,
                                 [np.asarray(t.target_vector(), float) for t in terms], self.terminal,
                                 alpha, beta, self.baumgarte is not None)

    def _calc(self, data, x, u):
        k = data.knot = Knot(self.system, x, None if self.terminal else u, self.baumgarte, self.cols)
        data.xout[:] = 0.0 if self.terminal else k.ddq
        data.cost = 0.0
        for term, ad in zip(self.costs, data.activations):
            term.activation.calc(ad, term.residual(k))
            data.cost += term.weight * ad.a_value

    def calcDiff(self, data, x, u=None):
        """Derivatives at the ``(x, u)`` of the last :meth:`calc`; ``nan`` where it failed or they do."""
        ran_compiled = data.knot is None and data.error is None       # the last calc ran the compiled knot
        if ran_compiled and kernels.compiled("planner_knot") and self._compiled_knot(data, x, u, True):
            return
        try:
            if data.knot is None:
                if data.error is not None:
                    raise data.error
                self._calc(data, x, u)              # the last calc ran compiled: the reference's knot
            self._calc_diff(data)
        except (CoopPinError, np.linalg.LinAlgError) as e:
            data.error = e
            for name in ("Fx", "Fu", "Lx", "Lu", "Lxx", "Lxu", "Luu"):
                getattr(data, name)[:] = np.nan

    def _calc_diff(self, data):
        k = data.knot
        nv = k.nv
        if not self.terminal:
            d = k.differentiate()
            data.Fx[:, :nv], data.Fx[:, nv:], data.Fu[:] = d.ddq_dq, d.ddq_dv, d.ddq_dtau
        Lx, Lu = np.zeros(2 * nv), np.zeros(nv)
        Lxx, Lxu, Luu = np.zeros((2 * nv, 2 * nv)), np.zeros((2 * nv, nv)), np.zeros((nv, nv))
        for term, ad in zip(self.costs, data.activations):
            r = term.residual(k)
            term.activation.calcDiff(ad, r)
            Rq, Rv, Ru = term.jacobians(k)
            Rx = np.hstack([np.zeros((len(r), nv)) if Rq is None else Rq, np.zeros((len(r), nv)) if Rv is None else Rv])
            g, H = term.weight * ad.Ar, term.weight * ad.Arr
            Lx += Rx.T @ g
            Lxx += Rx.T @ H @ Rx
            if Ru is not None:
                Lu += Ru.T @ g
                Lxu += Rx.T @ H @ Ru
                Luu += Ru.T @ H @ Ru
        data.Lx[:], data.Lu[:], data.Lxx[:], data.Lxu[:], data.Luu[:] = Lx, Lu, Lxx, Lxu, Luu

    def quasiStatic(self, data, x, maxiter=0, tol=0.0):
        """The torques that hold the chain still at ``x``'s joint positions, free of internal
        wrenches: :func:`internal_free_static_torques` (Crocoddyl's hook for the initial guess)."""
        nv = len(x) // 2
        return internal_free_static_torques(self.system, x[:nv])


def _finite(x, u) -> bool:
    """``x`` and ``u`` (None at a terminal knot) hold only finite numbers."""
    return bool(np.isfinite(x).all() and (u is None or np.isfinite(u).all()))


class ClosedChainActionData(crocoddyl.DifferentialActionDataAbstract):
    """Crocoddyl's data of :class:`ClosedChainActionModel`, with one activation data per cost
    term, the last :class:`~coop_pin.optimal.knot.Knot` and the last error (None if none; both
    None after a compiled call), and the compiled knot's view of Crocoddyl's arrays."""

    def __init__(self, model):
        crocoddyl.DifferentialActionDataAbstract.__init__(self, model)
        self.activations = [c.activation.createData() for c in model.costs]
        self.knot = self.error = None
        self.thread = self.kernel = self.buffers = None

    def compiled_knot(self, model):
        """``(kernel, buffers)``: this thread's ``GaussKernel`` of the system
        (:func:`~coop_pin.dynamics.compiled.kernel_for`) and the ``KnotBuffers`` on this data's
        arrays (Crocoddyl's memory, which lives as long as this data), made on the first call of
        each thread; ``model.knot_costs`` made too on its first call."""
        if self.thread != threading.get_ident():
            self.kernel = kernel_for(model.system, stack_for(model.system))
            self.buffers = self.kernel.knot_buffers(self.xout, self.Fx, self.Fu, self.Lx, self.Lu, self.Lxx,
                                                    self.Lxu, self.Luu)
            self.thread = threading.get_ident()
            if model.knot_costs is None:
                model.knot_costs = model.compiled_costs(self.kernel)
        return self.kernel, self.buffers
