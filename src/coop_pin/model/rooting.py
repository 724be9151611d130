"""Re-rooting a fixed-base model: the one place where what hangs on the universe changes frame.

A reduced arm model's universe is some frame b (the URDF root, then the arm's mount); rooting it
at another frame a with ``aMb`` left-multiplies by ``aMb`` everything attached to the universe --
root joint placements, universe-fixed frames and geometries, the inertia locked on the universe --
and leaves joint and frame indices and the bodies' own inertias (in their joint frames) unchanged.
The registry (:mod:`.robots`) uses it to root an arm at its mount (``aMb`` = mount^-1 in the URDF
root), the :class:`~coop_pin.model.arm.Arm` to root it in the world at its base (``aMb`` = ``wMb``).
(``pin.appendModel(pin.Model(), model, 0, aMb)`` gives the same numbers but renumbers the frames of
models with several universe-fixed frames, e.g. Baxter's.)
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def rerooted_model(model: pin.Model, aMb: pin.SE3, gravity=None) -> pin.Model:
    """Copy of ``model`` (rooted at frame b) rooted at frame a; ``model`` itself is not modified.

    Parameters
    ----------
    model : pinocchio.Model
        Fixed-base model whose universe is frame b.
    aMb : pinocchio.SE3
        Placement of b in a.
    gravity : array_like, shape (3,), optional
        Gravity in a's axes, m/s^2, for the copy; default: the model's gravity rotated into a.
    """
    m = pin.Model(model)
    for j in range(1, m.njoints):
        if m.parents[j] == 0:
            m.jointPlacements[j] = aMb * m.jointPlacements[j]
    for k in range(1, m.nframes):
        if m.frames[k].parentJoint == 0:
            m.frames[k].placement = aMb * m.frames[k].placement
    m.frames[0].placement = pin.SE3.Identity()                   # the universe is frame a
    m.inertias[0] = aMb.act(m.inertias[0])
    g = aMb.rotation @ model.gravity.linear if gravity is None else np.asarray(gravity, dtype=float)
    m.gravity = pin.Motion(g, np.zeros(3))
    return m


def rerooted_geometry(geometry: pin.GeometryModel, aMb: pin.SE3) -> pin.GeometryModel:
    """Copy of ``geometry`` (placed on a model rooted at b) for the model rooted at a.

    Geometries fixed to the universe are left-multiplied by ``aMb``; the others sit in their
    joint frames and are unchanged, as are the parent joint and frame indices.
    """
    g = geometry.copy()
    for obj in g.geometryObjects:
        if obj.parentJoint == 0:
            obj.placement = aMb * obj.placement
    return g
