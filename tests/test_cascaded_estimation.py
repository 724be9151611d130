"""SE(3) cascaded grasp estimation (4.14)-(4.25): Wahba's rotation, the velocity-form
displacement, the PE monitor, and one closed-chain run of the dual-Panda beam.

Expected values: known random rotations/displacements for synthetic rigid motions, and the
scenario's own grasps (``oMee_1^-1 oMee_2``) for the simulated arms."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import load_scenario
from coop_pin.estimation.cascaded import cascaded_estimate, ee_local_twists, relative_displacement, wahba_rotation
from coop_pin.experiments.rotation_drive import drive_rotation
from coop_pin.model.errors import InputError

ROT_TOL, POS_TOL = 1e-9, 1e-9


def _rigid_local_twists(t, omega_world, v1_world, R1, R2, r12):
    """Local twists of two EEs on one rigid body (EE 1 fixed orientation R1 for simplicity)."""
    out = np.empty((len(t), 2, 6))
    for k, (w, v1) in enumerate(zip(omega_world, v1_world)):
        v2 = v1 + np.cross(w, R1 @ r12)
        out[k, 0] = np.r_[R1.T @ v1, R1.T @ w]
        out[k, 1] = np.r_[R2.T @ v2, R2.T @ w]
    return out


def _case(omega_fn):
    rng = np.random.default_rng(0)
    R1, R12 = pin.exp3(rng.normal(size=3)), pin.exp3(rng.normal(size=3))
    r12 = np.array([0.6, -0.2, 0.3])
    t = np.linspace(0, 4, 801)
    w = omega_fn(t)
    v1 = np.stack([np.sin(t), np.cos(2 * t), 0.3 + 0 * t], -1) * 0.2
    return t, _rigid_local_twists(t, w, v1, R1, R1 @ R12, r12), R12, r12


def test_wahba_recovers_known_rotation_with_noise():
    rng = np.random.default_rng(1)
    R = pin.exp3(rng.normal(size=3))
    b = rng.normal(size=(200, 3))
    assert np.allclose(wahba_rotation(b @ R.T, b), R, atol=ROT_TOL)
    noisy = wahba_rotation(b @ R.T + 1e-3 * rng.normal(size=b.shape), b)
    assert np.linalg.norm(pin.log3(noisy.T @ R)) < 1e-3
    assert abs(np.linalg.det(noisy) - 1) < 1e-12


def test_cascade_on_coning_motion_is_exact():
    t, tw, R12, r12 = _case(lambda t: np.stack([0.7 * np.cos(t), 0.7 * np.sin(t), 0.4 + 0 * t], -1))
    est = cascaded_estimate(t, tw, 1.0)
    assert est.excited, est.message
    assert np.allclose(est.R[0], R12, atol=ROT_TOL) and np.allclose(est.r[0], r12, atol=POS_TOL)


def test_fixed_axis_is_flagged_and_really_ambiguous():
    axis = np.array([0.0, 0.6, 0.8])
    t, tw, R12, r12 = _case(lambda t: (1 + 0.5 * np.sin(t))[:, None] * axis)
    est = cascaded_estimate(t, tw, 1.0)
    assert not est.excited and est.R is None and est.r is None
    assert est.alpha1 < 1e-9 * est.alpha2, "S(omega) about a fixed axis has rank 2: the Gram is singular (A.12)"
    # a different grasp explains the data equally well: turn about omega, shift along omega
    w1 = tw[:, 0, 3:]
    a = w1[0] / np.linalg.norm(w1[0])
    R_alt = pin.exp3(0.4 * a) @ R12
    assert np.allclose(w1, tw[:, 1, 3:] @ R_alt.T, atol=1e-9), "rotations about omega are unobservable"
    y = tw[:, 1, :3] @ R12.T - tw[:, 0, :3]
    assert np.allclose(np.cross(w1, r12 + 0.3 * a), y, atol=1e-9), "shifts along omega are unobservable"


def test_relative_displacement_sign():
    w = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    r = np.array([0.5, 0.2, -0.1])
    assert np.allclose(relative_displacement(np.zeros((2, 3)), np.cross(w, r), w), r)


@pytest.fixture(scope="module")
def beam_run():
    system = load_scenario("robots/dual_panda_beam.toml")
    rot = lambda t: [0.15 * np.sin(np.pi * t), 0.15 * np.sin(1.7 * np.pi * t), 0.0]  # noqa: E731
    return system, drive_rotation(system, rot, 1.2, 4e-3)


def test_dual_panda_pe_run_recovers_grasp(beam_run):
    system, traj = beam_run
    assert traj.residual.max() < 1e-9
    tw = np.array([ee_local_twists(system, list(q), list(v)) for q, v in zip(traj.q, traj.v)])
    est = cascaded_estimate(traj.t, tw, 1.0)
    true = system.grasps[0].inverse() * system.grasps[1]
    assert est.excited, est.message
    assert np.linalg.norm(pin.log3(est.R[0].T @ true.rotation)) < 1e-6
    assert np.linalg.norm(est.r[0] - true.translation) < 1e-6


def test_bad_inputs_named():
    with pytest.raises(InputError) as e:
        cascaded_estimate(np.arange(3.0), np.zeros((3, 1, 6)), 1.0)
    assert e.value.name == "twists" and e.value.value.shape == (3, 1, 6), "one EE only: N >= 2 needed"
    with pytest.raises(InputError) as e:
        drive_rotation(None, None, 1.0, 0.01, kp=-1.0)
    assert e.value.name == "kp" and e.value.value == -1.0
