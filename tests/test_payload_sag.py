"""The static sag of a held object under an unknown payload: position-based impedance in series
with its joint PD (coop_pin.analysis.series_compliance), against the closed loop and Theorem 5."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.analysis import apparent_dynamics, ee_compliance, object_displacement
from coop_pin.control.coordination import ObjectCoordinator
from coop_pin.control.task_run import LoopSettings, run_task
from coop_pin.control.tasks import make_task
from coop_pin.experiments.payload_sag import payload_sag
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_blocks
from coop_pin.model.impedance_params import ImpedanceParams, per_ee_arrays
from coop_pin.model.perturbation import perturbed_arm, perturbed_object, with_object

PAYLOAD = 1.0          # kg
KP = 1000.0            # 1/s^2, the lift campaign's joint PD
DURATION = 5.0         # s: the campaign's lift (3 s), then 2 s to settle (slowest apparent pole 1.9 1/s)
AGREE = 0.01           # the prediction within 1 % of the simulated displacement
THEOREM5_MISS = 0.05   # Theorem 5's stiffness alone misses by more than this (it is 8 %)


def lifted(system, feedforward, link_mass_error):
    """The lift campaign's task with an unknown payload: the arms' rest configuration, object pose, error."""
    loaded = with_object(system, perturbed_object(system.object, PAYLOAD))
    task = make_task("lift", loaded.object_pose0)
    coordinator = ObjectCoordinator.from_system(loaded, task, obj=system.object)
    models = [perturbed_arm(arm, mass_scale=1.0 + link_mass_error) for arm in loaded.arms]
    res = run_task(loaded, task, DURATION, LoopSettings(kp=KP, feedforward=feedforward), coordinator=coordinator,
                   models=models, record_every=100, reachability=False)
    q = [qi[:arm.nq] for qi, arm in zip(res.trajectory.q[-1], loaded.arms)]
    pose = res.trajectory.object_pose[-1]
    wMo, wMo_d = pin.XYZQUATToSE3(pose), pin.XYZQUATToSE3(res.object_pose_desired[-1])
    dx = np.concatenate([pose[:3] - res.object_pose_desired[-1, :3], pin.log3(wMo.rotation @ wMo_d.rotation.T)])
    return q, wMo, models, dx


@pytest.mark.parametrize("feedforward, link_mass_error", [("motion", 0.0), ("motion", 0.05), ("none", 0.0)])
def test_rest_displacement_is_impedance_in_series_with_joint_pd(systems, feedforward, link_mass_error):
    system = systems["dual_panda_beam"]
    q, wMo, models, simulated = lifted(system, feedforward, link_mass_error)
    predicted = payload_sag(system, q, wMo, PAYLOAD, KP, models=models, feedforward=feedforward)
    miss = np.linalg.norm(predicted - simulated) / np.linalg.norm(simulated)
    assert miss < AGREE, f"series prediction {predicted} vs loop {simulated}: {miss:.2%}"
    if link_mass_error:
        return                                  # the gravity offset, not the springs, makes the rest of the error
    theorem5 = 9.81 * PAYLOAD / (2 * ImpedanceParams().k)
    assert abs(theorem5 - np.linalg.norm(simulated[:3])) / np.linalg.norm(simulated[:3]) > THEOREM5_MISS


def test_infinitely_stiff_joints_give_theorem_5(systems):
    """K_P -> inf without the feed-forward term: C_i -> K_i^-1, and the object stiffness is
    Theorem 5's K (3.39) of coop_pin.analysis.apparent_dynamics."""
    system = systems["dual_panda_beam"]
    wMo, params = system.object_pose(system.q0), ImpedanceParams()
    r = system.grasp_vectors(wMo)
    C = [ee_compliance(params, arm.jacobian(q), arm.joint_inertia(q), 1e12, "none")
         for arm, q in zip(system.arms, system.q0)]
    w = np.array([1.0, -2.0, -9.81, 0.3, 0.1, -0.2])
    p = per_ee_arrays([params] * system.N)
    K = apparent_dynamics(r, **p, m_o=system.object.mass, J_o=wMo.rotation @ system.object.inertia @ wMo.rotation.T).K
    np.testing.assert_allclose(object_displacement(grasp_blocks(r), np.array(C), w), np.linalg.solve(K, w),
                               rtol=1e-8, atol=1e-12)


def test_bad_shapes_and_gains_named(panda):
    q = np.array([0.0, 0.3, 0.0, -1.8, 0.0, 2.1, 0.8])
    with pytest.raises(InputError) as e:
        ee_compliance(ImpedanceParams(), panda.jacobian(q), panda.joint_inertia(q), -1.0)
    assert e.value.name == "kp"
    with pytest.raises(InputError) as e:
        object_displacement(np.zeros((2, 6, 6)), np.zeros((3, 6, 6)), np.zeros(6))
    assert e.value.name == "C"
