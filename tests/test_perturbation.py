"""The one model perturbation (coop_pin.model.perturbation) against an independent sum over bodies.

``Lambda(q) = sum_j m_j Jc_j^T Jc_j + Jw_j^T R_j I_j R_j^T Jw_j`` (COM linear and angular
Jacobians of body j, rotational inertia I_j about its COM in joint axes): a mass scale
multiplies both terms of its body, an inertia scale the second only.
"""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import Arm, InputError, load_scenario
from coop_pin.model.perturbation import perturbed_arm, perturbed_object, with_object
from coop_pin.model.spatial import se3_from_xyz_rpy

TOL = 1e-10   # kg m^2: a sum of 7 body terms against Pinocchio's CRBA


@pytest.fixture(scope="module")
def arm():
    return Arm.from_robot("panda", base=se3_from_xyz_rpy([0.2, 0.1, 0.4], [0.5, -0.3, 1.2]))


def body_terms(arm: Arm, q) -> tuple[np.ndarray, np.ndarray]:
    """Per-body translational and rotational parts of Lambda(q), shape (nbodies, n, n) each."""
    model, data = arm.model, arm.model.createData()
    pin.computeJointJacobians(model, data, q)
    trans, rot = [], []
    for j in range(1, model.njoints):
        Jj = pin.getJointJacobian(model, data, j, pin.LOCAL_WORLD_ALIGNED)    # at joint origin, world axes
        Y, R = model.inertias[j], data.oMi[j].rotation
        Jc = Jj[:3] - pin.skew(R @ Y.lever) @ Jj[3:]                           # at the COM
        trans.append(Y.mass * Jc.T @ Jc)
        rot.append(Jj[3:].T @ R @ Y.inertia @ R.T @ Jj[3:])
    return np.array(trans), np.array(rot)


def test_scales_mean_mass_with_inertia_and_inertia_alone(arm):
    rng = np.random.default_rng(0)
    q = rng.uniform(arm.lower, arm.upper)
    trans, rot = body_terms(arm, q)
    assert np.allclose(trans.sum(0) + rot.sum(0), arm.joint_inertia(q), atol=TOL), "reference sum != CRBA"
    s_m, s_i = rng.uniform(0.7, 1.3, 7), rng.uniform(0.7, 1.3, 7)
    expected = np.einsum("j,jab->ab", s_m, trans) + np.einsum("j,jab->ab", s_m * s_i, rot)
    assert np.allclose(perturbed_arm(arm, s_m, s_i).joint_inertia(q), expected, atol=TOL)
    assert np.allclose(perturbed_arm(arm, inertia_scale=1.5).joint_inertia(q), trans.sum(0) + 1.5 * rot.sum(0),
                       atol=TOL), "a scalar inertia scale applies to every body"


def test_gravity_scales_with_mass_only(arm):
    q = np.random.default_rng(1).uniform(arm.lower, arm.upper)
    zero = np.zeros(7)
    g = arm.nonlinear_effects(q, zero)
    assert np.allclose(perturbed_arm(arm, 1.2).nonlinear_effects(q, zero), 1.2 * g, atol=1e-10)
    assert np.allclose(perturbed_arm(arm, inertia_scale=3.0).nonlinear_effects(q, zero), g, atol=1e-10)


def test_nominal_arm_is_left_alone_and_bad_scales_are_named(arm):
    before = pin.Model(arm.model)
    heavy = perturbed_arm(arm, 2.0, payload_mass=1.0)
    assert arm.model == before and heavy.name == "panda~"
    for kwargs, name in (({"mass_scale": 0.0}, "mass_scale"), ({"inertia_scale": np.ones(6)}, "inertia_scale"),
                         ({"payload_mass": -1.0}, "payload_mass"), ({"payload_com": (0, 0)}, "payload_com")):
        with pytest.raises(InputError) as err:
            perturbed_arm(arm, **kwargs)
        assert err.value.name == name


def test_a_perturbed_object_is_the_same_body_at_another_density():
    system = load_scenario("dual_panda_beam")
    obj, dm = system.object, 0.6
    heavy = perturbed_object(obj, dm)
    R = pin.exp3(np.array([0.3, -0.2, 0.9]))
    assert np.allclose(heavy.spatial_inertia(R), (obj.mass + dm) / obj.mass * obj.spatial_inertia(R), atol=1e-15)
    moved = with_object(system, heavy)
    assert type(moved) is type(system) and moved.object is heavy and system.object is obj
    assert moved.grasps[1] == system.grasps[1] and moved.object_pose0 == system.object_pose0
    assert max(moved.closure_residual(moved.q0)) < 1e-9, "the object's mass does not enter the closure"
    for bad in (-obj.mass, float("nan")):
        with pytest.raises(InputError) as err:
            perturbed_object(obj, bad, "payload_error")
        assert err.value.name == "payload_error" and np.array_equal(err.value.value, bad, equal_nan=True)
