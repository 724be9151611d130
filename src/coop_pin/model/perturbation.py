"""Perturbed copies of an arm: other body inertias, optionally a payload, the same kinematics.

One meaning for every caller, the estimated models ``Lambda_hat, Gamma_hat`` of the feedback
linearization (2.5) as well as the "true" robot of Lemma 3 (thesis section 3.5). Body j's
spatial inertia (mass ``m_j``, centre of mass ``c_j``, rotational inertia ``I_j`` about the COM,
in joint j's frame) becomes

    m_j -> s_m,j m_j,    c_j -> c_j,    I_j -> s_m,j s_I,j I_j,

i.e. the **mass scale** ``s_m`` multiplies the whole spatial inertia about the COM (same
shape, other density) and the **inertia scale** ``s_I`` changes the rotational inertia about
the COM alone (other shape). Positive scales keep every body physically valid (positive mass,
triangle inequalities of the principal moments). Then an optional point-mass payload is
added on the end effector's body.

The object gets the same kind of mass scale: :func:`perturbed_object` changes its mass by
``dm`` and its rotational inertia about the COM by the same factor ``(m_o + dm) / m_o`` (same
shape and COM, other density); :func:`with_object` puts such an object into a copy of a
closed chain (the "true" heavier object of a campaign, or the coordinator's belief).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError
from coop_pin.model.system import ClosedChain, RigidObject


def perturbed_arm(arm: Arm, mass_scale=1.0, inertia_scale=1.0, payload_mass: float = 0.0,
                  payload_com=(0.0, 0.0, 0.0), name: str | None = None) -> Arm:
    """A copy of ``arm`` with scaled body inertias and an optional payload (module docstring).

    Parameters
    ----------
    arm : Arm
        Nominal arm; it is not modified.
    mass_scale : float or array_like, shape (nbodies,)
        ``s_m``: factor of each body's mass and of its rotational inertia about its COM;
        one float for every body or one factor per body (joint order), > 0.
    inertia_scale : float or array_like, shape (nbodies,)
        ``s_I``: further factor of each body's rotational inertia about its COM, > 0.
    payload_mass : float
        Point mass, kg, >= 0, rigidly attached to the end effector (added to the inertia of
        the EE frame's parent joint after the scaling).
    payload_com : array_like, shape (3,)
        Payload position in the **EE frame**, m.
    name : str, optional
        Defaults to ``arm.name + "~"``.

    Returns
    -------
    Arm
        Same base, EE frame, gravity, limits and visual geometry (:meth:`Arm.derived`).
    """
    nb = arm.model.njoints - 1
    s_m = _scales(mass_scale, nb, "mass_scale")
    s_i = _scales(inertia_scale, nb, "inertia_scale")
    if not (np.isfinite(payload_mass) and payload_mass >= 0.0):
        raise InputError("payload_mass", payload_mass, "a mass >= 0 kg")
    com = np.asarray(payload_com, dtype=float)
    if com.shape != (3,):
        raise InputError("payload_com", payload_com, "3 coordinates in the EE frame, m")

    def edit(model: pin.Model) -> None:
        for j in range(1, model.njoints):
            Y = model.inertias[j]
            model.inertias[j] = pin.Inertia(s_m[j - 1] * Y.mass, Y.lever.copy(), s_m[j - 1] * s_i[j - 1] * Y.inertia)
        if payload_mass > 0.0:
            frame = model.frames[arm.ee_id]
            Y_ee = pin.Inertia(payload_mass, com, np.zeros((3, 3)))          # point mass, EE frame
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + frame.placement.act(Y_ee)

    return arm.derived(edit, name=arm.name + "~" if name is None else name)


def perturbed_object(obj: RigidObject, mass_change: float, name: str = "mass_change") -> RigidObject:
    """``obj`` with mass ``m_o + mass_change`` and inertia ``I_o (m_o + mass_change) / m_o``.

    Parameters
    ----------
    obj : RigidObject
        Nominal object; it is not modified (the box and mesh are shared).
    mass_change : float
        ``dm``, kg; ``m_o + dm`` must be finite and > 0.
    name : str
        The caller's name of ``mass_change`` in the error (``"payload_error"``).

    Returns
    -------
    RigidObject
        Mass ``m_o + dm``, kg; rotational inertia about the COM in object axes scaled by
        ``(m_o + dm) / m_o``, kg m^2 (the same principal axes, so {o} stays where it is).

    Raises
    ------
    InputError
        ``name``, ``mass_change``, unless ``m_o + dm`` is finite and > 0.
    """
    mass = obj.mass + mass_change
    if not (np.isfinite(mass) and mass > 0.0):
        raise InputError(name, mass_change, f"a mass change > -m_o = {-obj.mass:g} kg")
    return dataclasses.replace(obj, mass=mass, inertia=obj.inertia * (mass / obj.mass))


def with_object(system: ClosedChain, obj: RigidObject) -> ClosedChain:
    """A copy of ``system`` (same class, arms, grasps, name, gravity, ``object_pose0`` and ``q0``)
    holding ``obj``. The object's inertia does not enter the closure, so ``q0`` still closes
    the chain; the scenario text, which describes the old object, is not carried over."""
    out = type(system)(system.arms, obj, system.grasps, name=system.name, gravity=system.gravity)
    out.object_pose0, out.q0 = system.object_pose0, system.q0
    return out


def _scales(scale, n: int, what: str) -> np.ndarray:
    """``scale`` as n factors (a float repeated); each finite and > 0."""
    s = np.broadcast_to(np.asarray(scale, dtype=float), (n,)) if np.ndim(scale) == 0 else np.asarray(scale, float)
    if s.shape != (n,) or not np.all(np.isfinite(s) & (s > 0)):
        raise InputError(what, scale, f"a factor > 0 or {n} factors > 0 (one per body)")
    return s
