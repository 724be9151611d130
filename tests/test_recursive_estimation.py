"""Recursive SE(3) grasp estimation (4.14)-(4.25) with the online PE gate (A.12).

Expected values: known rotations/displacements of synthetic rigid motions, the batch PE
measure :func:`pe_measure` (an independent, vectorized formulation of the same Gram), and
the scenario's own grasps (``oMee_1^-1 oMee_j``) for the simulated arms."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import load_scenario
from coop_pin.estimation.cascaded import ee_local_twists
from coop_pin.estimation.excitation import orientation_regressor, pe_measure
from coop_pin.estimation.recursive import RecursiveGraspEstimator, WindowedGram
from coop_pin.experiments.rotation_drive import drive_rotation
from coop_pin.model.errors import InputError

ROT_TOL, POS_TOL = 1e-6, 1e-6     # rad, m: converged estimates of noise-free data
GRAM_TOL = 1e-12                  # relative, online vs batch Gram (same trapezoidal rule)
DT = 1e-3
SIM_TOL = 1e-4                    # rad, m: 1.2 s of a 250 Hz drive (the issue asks 1e-3)


def _rigid(t, omega_world, R1, R12, r12):
    """Local twists (T, 2, 6) of two EEs on one rigid body; EE 1 keeps orientation R1."""
    out = np.empty((len(t), 2, 6))
    for k, (tk, w) in enumerate(zip(t, omega_world)):
        v1 = 0.2 * np.array([np.sin(tk), np.cos(2 * tk), 0.3])
        v2 = v1 + np.cross(w, R1 @ r12)
        out[k, 0] = np.r_[R1.T @ v1, R1.T @ w]
        out[k, 1] = np.r_[(R1 @ R12).T @ v2, (R1 @ R12).T @ w]
    return out


def _case(omega_fn, duration=4.0):
    rng = np.random.default_rng(0)
    R1, R12 = pin.exp3(rng.normal(size=3)), pin.exp3(rng.normal(size=3))
    r12 = np.array([0.6, -0.2, 0.3])
    t = np.arange(int(round(duration / DT)) + 1) * DT
    return t, _rigid(t, omega_fn(t), R1, R12, r12), R12, r12


def _biased(R12, r12):
    """A start 0.3 rad and 3 cm off the truth."""
    return pin.exp3(0.3 * np.array([0.6, 0.0, 0.8])) @ R12, r12 + np.array([0.0, 0.03, 0.0])


def _run(t, tw, R0, r0, **kw):
    est = RecursiveGraspEstimator(R0[None], r0[None], DT, **kw)
    states = [est.update(tk, x) for tk, x in zip(t, tw)]
    return est, states


def _coning(t):
    return np.stack([0.7 * np.cos(t), 0.7 * np.sin(t), 0.4 + 0 * t], -1)


def test_online_gram_equals_batch_pe_measure():
    t, tw, _, _ = _case(_coning, 1.5)
    gram = WindowedGram(0.5, DT)
    for x in tw:
        gram.add(x[0, 3:])
    batch = pe_measure(orientation_regressor(tw[-501:, 0, 3:]), t[-501:], 0.5)
    lo, hi = gram.eigenvalues()
    assert gram.full
    assert abs(lo - batch.alpha1) <= GRAM_TOL * hi and abs(hi - batch.alpha2) <= GRAM_TOL * hi


def test_exciting_motion_converges_from_03_rad_3_cm_staying_on_so3():
    t, tw, R12, r12 = _case(_coning)
    R0, r0 = _biased(R12, r12)
    est = RecursiveGraspEstimator(R0[None], r0[None], DT)
    worst_orth = 0.0
    for tk, x in zip(t, tw):
        est.update(tk, x)
        worst_orth = max(worst_orth, np.abs(est.R[0] @ est.R[0].T - np.eye(3)).max())
    assert worst_orth < 1e-12, "the multiplicative update keeps the estimate on SO(3)"
    assert est.monitor.excited and est.monitor.updates > 0.8 * len(t)
    assert np.linalg.norm(pin.log3(est.R[0].T @ R12)) < ROT_TOL
    assert np.linalg.norm(est.r[0] - r12) < POS_TOL


def test_no_update_before_one_window_of_data():
    t, tw, R12, r12 = _case(_coning, 0.3)
    R0, r0 = _biased(R12, r12)
    est, states = _run(t, tw, R0, r0, window=0.5)
    assert not any(s.excited or s.window_full for s in states)
    assert np.array_equal(est.R[0], R0) and np.array_equal(est.r[0], r0)


def test_fixed_axis_withholds_every_update():
    axis = np.array([0.0, 0.6, 0.8])
    t, tw, R12, r12 = _case(lambda t: (1 + 0.5 * np.sin(t))[:, None] * axis)
    R0, r0 = _biased(R12, r12)
    est, states = _run(t, tw, R0, r0)
    assert states[-1].window_full and states[-1].lambda_max > 0.1
    assert not any(s.excited for s in states) and est.monitor.updates == 0
    assert np.array_equal(est.R[0], R0) and np.array_equal(est.r[0], r0), "no update without PE"


def test_without_gate_the_fixed_axis_drifts_along_the_unobservable_directions():
    """The gate matters: forced updates (threshold ~0) fit the data but not the grasp."""
    axis = np.array([0.0, 0.6, 0.8])
    t, tw, R12, r12 = _case(lambda t: (1 + 0.5 * np.sin(t))[:, None] * axis)
    R0, r0 = _biased(R12, r12)
    est, _ = _run(t, tw, R0, r0, min_excitation=1e-300)
    w1 = tw[:, 0, 3:]
    assert np.abs(w1 - tw[:, 1, 3:] @ est.R[0].T).max() < 1e-4, "the data are fitted"
    assert np.linalg.norm(pin.log3(est.R[0].T @ R12)) > 0.05, "but the rotation about omega is not found"


def test_bad_inputs_named():
    R, r = np.eye(3)[None], np.zeros((1, 3))
    cases = [(dict(R0=2 * R, r0=r, dt=DT), "R0"), (dict(R0=R, r0=np.zeros(3), dt=DT), "r0"),
             (dict(R0=R, r0=r, dt=-1.0), "dt"), (dict(R0=R, r0=r, dt=DT, window=0.0), "window"),
             (dict(R0=R, r0=r, dt=DT, forgetting=-1.0), "forgetting"),
             (dict(R0=R, r0=r, dt=DT, min_excitation=0.0), "min_excitation")]
    for kw, name in cases:
        with pytest.raises(InputError) as e:
            RecursiveGraspEstimator(**kw)
        assert e.value.name == name
    with pytest.raises(InputError) as e:
        RecursiveGraspEstimator(R, r, DT).update(0.0, np.zeros((3, 6)))
    assert e.value.name == "twists" and e.value.value.shape == (3, 6)


def test_closure_correction_moves_along_the_geodesic():
    """correct(M, g) leaves (1 - g) of the angle of R_hat^T R^m and of the displacement error (the
    geodesic of SO(3) from R_hat to R^m), stays on SO(3), and g = 1 lands on the measurement."""
    R12, r12 = _case(_coning, duration=0.01)[2:]
    R0, r0 = _biased(R12, r12)
    est, gain = RecursiveGraspEstimator(R0[None], r0[None], DT), 0.1
    angle0 = np.linalg.norm(pin.log3(R0.T @ R12))
    for n in range(1, 6):
        est.correct([pin.SE3(R12, r12)], gain)
        assert np.isclose(np.linalg.norm(pin.log3(est.R[0].T @ R12)), (1 - gain) ** n * angle0, rtol=1e-9)
        assert np.allclose(est.r[0] - r12, (1 - gain) ** n * (r0 - r12), atol=1e-15)
    assert np.allclose(est.R[0] @ est.R[0].T, np.eye(3), atol=1e-12)
    est.correct([pin.SE3(R12, r12)], 1.0)
    assert np.allclose(est.R[0], R12, atol=1e-12) and np.allclose(est.r[0], r12, atol=1e-15)
    truth = [pin.SE3(R12, r12)]
    for measured, g, name in ((truth, 0.0, "gain"), (truth, 1.5, "gain"), ([], 0.5, "measured")):
        with pytest.raises(InputError) as e:
            est.correct(measured, g)
        assert e.value.name == name


def test_dual_panda_simulated_run_recovers_grasp():
    system = load_scenario("robots/dual_panda_beam.toml")
    rot = lambda t: [0.15 * np.sin(np.pi * t), 0.15 * np.sin(1.7 * np.pi * t), 0.0]  # noqa: E731
    dt = 4e-3
    traj = drive_rotation(system, rot, 1.2, dt)
    true = system.grasps[0].inverse() * system.grasps[1]
    R0, r0 = _biased(true.rotation, true.translation)
    est = RecursiveGraspEstimator(R0[None], r0[None], dt, window=0.3)
    for tk, q, v in zip(traj.t, traj.q, traj.v):
        est.update(tk, ee_local_twists(system, list(q), list(v)))
    assert est.monitor.updates > 0
    assert np.linalg.norm(pin.log3(est.R[0].T @ true.rotation)) < SIM_TOL
    assert np.linalg.norm(est.r[0] - true.translation) < SIM_TOL
