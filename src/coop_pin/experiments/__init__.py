"""Studies that combine layers: the 3.4.1 arm push (:mod:`.arm_push`), object rotation drives for
identification (:mod:`.rotation_drive`), Theorem 7 on the beam (:mod:`.theorem7_bound`,
:mod:`.theorem7_hold`; with a per-arm robust term inside the closed chain, :mod:`.theorem7_robust`),
Definition 1 internal wrenches along a closed-loop run (:mod:`.internal_wrenches`) and online
adaptive cooperation in SE(3) (:mod:`.adaptive_cooperation`)."""

from coop_pin.experiments.arm_push import ArmPushRecord, push_arms

__all__ = ["ArmPushRecord", "push_arms"]
