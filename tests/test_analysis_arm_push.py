"""Section 3.4.1 on simulated Pandas: the object push (the plant's object wrench), and the
grey-box fit of (3.53) / (3.83) against Theorem 5's nominal values for the scenario's beam."""

from pathlib import Path

import numpy as np
import pytest

from coop_pin import load_scenario
from coop_pin.analysis import apparent_dynamics, fit_object_impedance, fit_second_order, push_disturbance
from coop_pin.control.task_run import LoopSettings
from coop_pin.experiments.arm_push import push_arms
from coop_pin.model.impedance_params import per_ee_arrays
from coop_pin.sim.simulator import Simulator

SCENARIO = "robots/dual_panda_beam.toml"
RATE, KP = 2000.0, 1e5  # Assumption 1 needs a stiff inner loop; see test_identified_mass_approaches_nominal
NOMINAL_TOL = 0.05


@pytest.fixture(scope="module")
def system():
    return load_scenario(Path(__file__).parents[1] / SCENARIO)


def _nominal(system):
    """Theorem 5 for the scenario: grasps, object inertia and the thesis' gains (LoopSettings)."""
    gains = per_ee_arrays([LoopSettings().impedance] * system.N)
    R = system.object_pose0.rotation
    return apparent_dynamics(system.grasp_vectors(system.object_pose0), **gains, m_o=system.object.mass,
                             J_o=R @ system.object.inertia @ R.T)


def test_object_wrench_acts_like_a_push_through_either_arm(system):
    """For rigid grasps (Assumption 2) the object wrench h_tilde_o at the COM does the virtual
    work of ``h_tilde_i = [f; t - r_i x f]`` on end effector i (3.69): joint torques
    ``J_i^T h_tilde_i`` on any one arm give the same motion, and that arm's wrist sensor (between
    end effector and object) then reads the constraint wrench plus h_tilde_i."""
    q, v = system.q0, [np.zeros(a.nv) for a in system.arms]
    h = np.array([4.0, -3.0, 2.0, 0.5, -0.4, 0.3])
    tau = [arm.nonlinear_effects(qi, vi) + 0.1 for arm, qi, vi in zip(system.arms, q, v)]
    sim = Simulator(system, method="kkt", object_wrench=h)
    pushed, unpushed = sim.dynamics(q, v, tau), Simulator(system, method="kkt").dynamics(q, v, tau)
    p_o = system.object_pose(q).translation
    for i, arm in enumerate(system.arms):
        r_i = arm.ee_pose(q[i]).translation - p_o
        h_i = np.concatenate([h[:3], h[3:] - np.cross(r_i, h[:3])])   # the same wrench about EE i
        tau_i = [t + (arm.jacobian(q[i]).T @ h_i if k == i else 0.0) for k, t in enumerate(tau)]
        via = Simulator(system, method="kkt").dynamics(q, v, tau_i)
        readings = via.wrenches.copy()
        readings[i] += h_i
        assert np.allclose(np.concatenate(pushed.ddq), np.concatenate(via.ddq), atol=1e-8), f"motion, arm {i}"
        assert np.allclose(pushed.wrenches, readings, atol=1e-7), f"wrist readings, arm {i}"
    assert np.abs(pushed.object_acceleration - unpushed.object_acceleration).max() > 1e-2, "the push acts"


def test_identification_3_53_on_simulated_arms(system):
    """x push of the dual-Panda beam (impedance-controlled arms, thesis gains): (3.54) +- 5 %."""
    W = push_disturbance(1.5, 1 / RATE, 10.0, 1.0, seed=0, axes=[0])
    rec = push_arms(system, W, RATE, LoopSettings(kp=KP))
    fit = fit_second_order(rec.t, rec.wrench[:, 0], rec.pose_error[:, 0])
    nom = _nominal(system)
    expected = np.array([nom.M[0, 0], nom.D[0, 0], nom.K[0, 0]])
    assert np.allclose(expected, [21.75, 360.0, 600.0])
    got = np.array([fit.mass, fit.damping, fit.stiffness])
    assert np.abs(got / expected - 1).max() < NOMINAL_TOL, got


@pytest.mark.slow
def test_identification_3_83_on_simulated_arms(system):
    """6-D push at 4 kHz with a stiffer inner loop (Assumption 1): (3.59)-structured fit within
    5 %; with handle F/T and motion-capture noise on the record within 10 %. At 2 kHz and
    K_P = 1e5 the rotational inertia about z comes out 11 % low (inner-loop compliance)."""
    rate = 4000.0
    W = push_disturbance(4.0, 1 / rate, 15.0, 2.0, seed=11)
    rec = push_arms(system, W, rate, LoopSettings(kp=3e5))
    rng = np.random.default_rng(2)
    w = rec.wrench + rng.normal(size=rec.wrench.shape) * np.array([0.3] * 3 + [0.02] * 3)
    e = rec.pose_error + rng.normal(size=rec.pose_error.shape) * np.array([2e-4] * 3 + [1e-3] * 3)
    nom = _nominal(system)
    for (ww, ee), tol in (((rec.wrench, rec.pose_error), NOMINAL_TOL), ((w, e), 0.10)):
        fit = fit_object_impedance(rec.t, ww, ee)
        for name in ("M", "D", "K"):
            rel = np.abs(np.diag(getattr(fit.dynamics, name)) / np.diag(getattr(nom, name)) - 1)
            assert rel.max() < tol, (name, rel)
