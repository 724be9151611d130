"""End-effector kinematics of one arm directly in world axes, for a controller's 1 kHz loop.

:class:`~coop_pin.model.arm.Arm` computes in its base frame and rotates every result into the world
(``wMee = base * bMee``, ``J = blkdiag(R_b, R_b) J_b``). A controller calls this twice per
period, so :class:`EEKinematics` instead owns a private copy of the arm's model with the base
placement folded into the joints and frames attached to the universe: Pinocchio's "world" is
then the real world, and the placement, the LOCAL_WORLD_ALIGNED Jacobian and the classical
acceleration come out in world axes with no extra products. Same quantities (to rounding) as
:meth:`Arm.ee_pose`, :meth:`Arm.jacobian` and :meth:`Arm.bias_acceleration`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from coop_pin.model.arm import Arm

LWA = pin.LOCAL_WORLD_ALIGNED


class EEKinematics:
    """World-axes EE placement, Jacobian (2.3) and ``Jdot v`` of one arm.

    Parameters
    ----------
    arm : Arm
        Its model is copied (the arm itself is not modified).
    """

    def __init__(self, arm: Arm):
        model = pin.Model(arm.model)
        for j in range(1, model.njoints):
            if model.parents[j] == 0:
                model.jointPlacements[j] = arm.base * model.jointPlacements[j]
        for k in range(model.nframes):
            if model.frames[k].parentJoint == 0:
                model.frames[k].placement = arm.base * model.frames[k].placement
        model.gravity = pin.Motion(np.asarray(arm.gravity, dtype=float), np.zeros(3))
        self.model, self.data, self.ee_id = model, model.createData(), arm.ee_id

    def state(self, q, v, a) -> tuple[pin.SE3, np.ndarray, np.ndarray]:
        """``(wMee, J, J a + Jdot v)`` at ``(q, v, a)`` from one forward-kinematics pass.

        Returns
        -------
        wMee : pinocchio.SE3
            EE placement in the world (a copy).
        J : ndarray, shape (6, nv)
            ``[v; w]`` of the EE origin, world axes.
        acceleration : ndarray, shape (6,)
            Classical EE acceleration at joint acceleration ``a``, world axes (``a = 0``: the
            bias ``Jdot v``).
        """
        model, data, ee = self.model, self.data, self.ee_id
        pin.forwardKinematics(model, data, q, v, a)
        wMee = pin.updateFramePlacement(model, data, ee)                      # returned by value
        pin.computeJointJacobians(model, data)
        J = pin.getFrameJacobian(model, data, ee, LWA)
        return wMee, J, pin.getFrameClassicalAcceleration(model, data, ee, LWA).vector

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian (2.3) at ``q``, shape (6, nv), world axes."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.ee_id, LWA)
