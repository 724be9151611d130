"""Reproduction of 4.4.5 ((4.81)-(4.89), N = 3) and the adaptive scheme's API.

Thesis claims checked (text of Figs. 4.8-4.12): without adaptation the object misses its goal
and turns more than pi/2, and EE 2's force is non-zero although only EE 3's grasp is biased;
with adaptation r_tilde_13 -> 0 within about 1.5 s, phi_tilde_13 -> 0, forces -> 0 and the
goal is reached. The printed law (4.78) and its sign-corrected version are run as well and
their actual behaviour is asserted."""

import numpy as np
import pytest

from coop_pin.estimation.estimators import GradientEstimator
from coop_pin.estimation.planar import AdaptiveCooperation, VelocityRegressionEstimator
from coop_pin.estimation.planar.metrics import convergence, settling_time
from coop_pin.model.errors import InputError

R_TRUE = np.array([[1.0, 0.0], [0.5, -0.86]])          # (4.81), (4.82)
PHI_TRUE = np.array([np.pi, np.pi / 2])
R_HAT0 = np.array([[1.0, 0.0], [0.5, -1.0]])           # (4.83), (4.84)
C = np.diag([0.01, 0.01, 0.01])                        # (4.88)
K_U, K_R = 10.0, 100.0                                 # (4.89)
GOAL = np.array([2.0, 1.0, np.pi / 2])                 # (4.87)
T_SIM, DT = 10.0, 0.01                                # recording interval; LSODA adapts its step
THESIS_R13_TIME = 1.5                                   # "converges within approximately 1.5 s"


def thesis_example(bias=0.3):
    """(4.84) prints phi_hat_13 = pi/2 + 0.3; the text of Fig. 4.10 says +0.5 rad."""
    return AdaptiveCooperation(R_TRUE, PHI_TRUE, R_HAT0, PHI_TRUE + np.array([0.0, bias]), C, K_U, K_R)


def test_without_adaptation_object_misses_goal():
    run = thesis_example().run(GOAL / T_SIM, T_SIM, DT, adapt=False)
    c = convergence(run, GOAL)
    assert c.goal_miss[0] > 0.2, f"expected a clear position miss, got {c.goal_miss[0]:.3f} m"
    assert run.object_pose[-1, 2] > np.pi / 2, "thesis: effective rotation greater than pi/2"
    assert np.linalg.norm(run.forces[-1, 1]) > 0.5, "EE 2's force is non-zero (all-to-all coupling)"
    assert np.allclose(run.r_error[-1], R_HAT0 - R_TRUE) and np.allclose(run.phi_error[-1], [0.0, 0.3])


@pytest.mark.parametrize("bias", [0.3, 0.5])
def test_default_estimator_reproduces_fig_4_10_to_4_12(bias):
    run = thesis_example(bias).run(GOAL / T_SIM, T_SIM, DT)
    c = convergence(run, GOAL)
    assert run.estimator == "ls"
    assert c.r_time[1] < THESIS_R13_TIME, f"r_tilde_13 settled (1 cm) at {c.r_time[1]:.2f} s"
    assert c.phi_time[1] < THESIS_R13_TIME and c.force_time < THESIS_R13_TIME, (c.phi_time, c.force_time)
    assert c.r_final.max() < 1e-3 and c.phi_final.max() < 1e-3 and c.force_final < 1e-3
    assert c.goal_miss[0] < 5e-3 and abs(c.goal_miss[1]) < 5e-3, c.goal_miss


def test_corrected_thesis_law_kills_forces_but_parameters_stall():
    """(4.78) with its sign corrected: forces -> 0 within ~1 s, but the force regressor W_u
    vanishes with them, so the estimates stop on a wrong but force-free grasp: r_tilde_12
    (unbiased at start) grows to several cm and nothing settles to 1 cm within T_sim."""
    run = thesis_example().run(GOAL / T_SIM, T_SIM, DT, estimator="corrected")
    c = convergence(run, GOAL)
    assert c.force_time < 2.0, c.force_time
    assert np.linalg.norm(run.r_error[:, 0], axis=-1).max() > 0.04, "r_tilde_12 is not 'close to zero'"
    assert c.r_final.max() > 0.01 and np.all(np.isinf(c.r_time)), (c.r_final, c.r_time)
    assert c.goal_miss[0] < 0.01, "tracking is still good"


def test_printed_law_4_78_drives_orientations_to_antipode():
    run = thesis_example().run(GOAL / T_SIM, 0.03, 1e-3, estimator="thesis")
    assert np.all(np.abs(run.phi_error[-1]) > 3.0), f"phi_tilde -> +-pi expected, got {run.phi_error[-1]}"


def test_printed_angle_law_4_57():
    """(4.57)-(4.58) as printed: on 4.4.5 the forces vanish (1.2 s) with phi_tilde ~0.06-0.09 rad
    and r_tilde_13 ~0.15 m left; with aligned frames (N = 2, phi_12 = 0) it runs to the antipode,
    where the default converges."""
    c = convergence(thesis_example().run(GOAL / T_SIM, T_SIM, DT, estimator="thesis-phi"), GOAL)
    assert c.force_time < 2.0 and c.r_final[1] > 0.1 and c.phi_final.min() > 0.03, (c.r_final, c.phi_final)
    sim = AdaptiveCooperation([[1.0, 0.0]], [0.0], [[1.0, 0.1]], [0.1], C, K_U, K_R)
    run = sim.run(GOAL / T_SIM, 2.0, DT, estimator="thesis-phi")
    assert abs(run.phi_error[-1, 0]) > 3.0, run.phi_error[-1]
    assert convergence(sim.run(GOAL / T_SIM, 2.0, DT), GOAL).r_time[0] < 1.0


@pytest.mark.parametrize("factor", [4, 10])
def test_faster_rotation_default_converges_corrected_stalls(factor):
    """4x / 10x the thesis' rotation: the default settles within 0.5 s; the corrected force
    law zeroes the forces even faster but r_tilde_12 (unbiased at start) stays at ~6 cm."""
    goal = GOAL * [1, 1, factor]
    c = convergence(thesis_example().run(goal / T_SIM, 2.0, DT), goal)
    assert c.r_time.max() < 0.5 and c.phi_time.max() < 0.5, (c.r_time, c.phi_time)
    c = convergence(thesis_example().run(goal / T_SIM, 2.0, DT, estimator="corrected"), goal)
    assert c.force_time < 0.5 and c.r_final[0] > 0.03, (c.force_time, c.r_final)


@pytest.mark.parametrize("estimator", ["ls", "corrected"])
def test_rk4_and_lsoda_agree(estimator):
    """The adaptive-step results are not integration artifacts. (The least-squares start with
    P0 = 1e6 is sensitive: RK4 at 0.1 ms and 0.05 ms differ by 2e-4 m in the first 0.1 s.)"""
    sim = thesis_example()
    a = sim.run(GOAL / T_SIM, 0.25, 0.01, estimator=estimator)
    b = sim.run(GOAL / T_SIM, 0.25, 2.5e-4, estimator=estimator, integrator="rk4")
    assert np.abs(a.r_error - b.r_error[::40]).max() < 2e-3 and np.abs(a.phi_error - b.phi_error[::40]).max() < 2e-3


def test_four_arms():
    """N = 4: the default settles within 1 s; here the corrected law settles too (~1.1 s)."""
    r = np.vstack([R_TRUE, [[0.0, -0.86]]])
    phi = np.r_[PHI_TRUE, 0.0]
    sim = AdaptiveCooperation(r, phi, r + [[0, 0], [0, -0.14], [0.1, 0.06]], phi + [0, 0.3, -0.3], C, K_U, K_R)
    run = sim.run(GOAL / T_SIM, 3.0, DT)
    c = convergence(run, GOAL)
    assert run.r_hat.shape == (len(run.t), 3, 2) and run.forces.shape == (len(run.t), 4, 2)
    assert c.r_time.max() < 1.0 and c.phi_time.max() < 1.0, (c.r_time, c.phi_time)
    c = convergence(sim.run(GOAL / T_SIM, 3.0, DT, estimator="corrected"), GOAL)
    assert c.r_time.max() < 1.5 and c.phi_time.max() < 1.5, (c.r_time, c.phi_time)


def test_default_with_measurement_noise():
    """White noise of 1 mm/s on the velocities and 0.01 N on the forces, sampled at 200 Hz:
    the default still settles to 1 cm (2.3-3.5 s over seeds 0-2, 0.87 s without noise)."""
    run = thesis_example().run(GOAL / T_SIM, 6.0, 5e-3, integrator="rk4", noise=(1e-3, 0.01))
    c = convergence(run, GOAL)
    assert c.r_time.max() < 4.5 and c.r_final.max() < 5e-3 and c.phi_final.max() < 2e-3, (c.r_time, c.r_final)
    assert np.isfinite(run.forces).all()


def test_record_shapes_and_callable_twist():
    run = thesis_example().run(lambda t: GOAL / T_SIM * (1 + 0 * t), 0.1, 0.01, integrator="rk4")
    T = len(run.t)
    assert run.t.shape == (T,) and T == 11
    assert run.r_hat.shape == run.r_error.shape == (T, 2, 2)
    assert run.phi_hat.shape == run.phi_error.shape == (T, 2)
    assert run.forces.shape == (T, 3, 2) and run.object_pose.shape == (T, 3)


def test_rk4_evaluates_the_model_four_times_a_step(monkeypatch):
    """The recording call at t_k is the step's first RK4 stage (not a fifth evaluation)."""
    sim, calls = thesis_example(), []
    respond = sim.respond
    monkeypatch.setattr(sim, "respond", lambda *a: calls.append(1) or respond(*a))
    run = sim.run(GOAL / T_SIM, 0.1, 0.01, integrator="rk4")
    steps = len(run.t) - 1
    assert len(calls) == 4 * steps + 1, f"{len(calls)} evaluations for {steps} steps (+1 for the last sample)"


def test_settling_time():
    t = np.arange(5.0)
    assert settling_time(t, [1, 1, 0, 0, 0], 0.5) == 2.0
    assert settling_time(t, [0, 0, 0, 0, 1], 0.5) == np.inf
    assert settling_time(t, np.zeros(5), 0.5) == 0.0


@pytest.mark.parametrize("args, name", [
    ((np.zeros((0, 2)), [], np.zeros((0, 2)), [], C, 1.0, 1.0), "r_true"),
    ((R_TRUE, PHI_TRUE, R_HAT0[:1], PHI_TRUE, C, 1.0, 1.0), "r_hat0"),
    ((R_TRUE, PHI_TRUE[:1], R_HAT0, PHI_TRUE, C, 1.0, 1.0), "phi_true"),
    ((R_TRUE, PHI_TRUE, R_HAT0, PHI_TRUE, -C, 1.0, 1.0), "compliance"),
    ((R_TRUE, PHI_TRUE, R_HAT0, PHI_TRUE, C, 1.0, -100.0), "K_r"),
    ((R_TRUE, PHI_TRUE, R_HAT0, PHI_TRUE, C, 0, 1.0), "K_u"),
])
def test_bad_parameters_named(args, name):
    with pytest.raises(InputError) as err:
        AdaptiveCooperation(*args)
    assert err.value.name == name
    assert err.value.value is args[("r_true", "phi_true", "r_hat0", "phi_hat0", "compliance", "K_u", "K_r").index(name)]


@pytest.mark.parametrize("kwargs, name, value", [
    (dict(dt=0.0), "dt", 0.0), (dict(dt=2.0), "duration", 1.0), (dict(estimator="magic"), "estimator", "magic"),
    (dict(integrator="euler"), "integrator", "euler"), (dict(noise=(1e-3, 0.0)), "noise", (1e-3, 0.0)),
    (dict(noise=(-1e-3, 0.0), integrator="rk4"), "noise", (-1e-3, 0.0)),
    (dict(xdot_o_desired=[1.0, 2.0]), "xdot_o_desired", [1.0, 2.0]),
])
def test_bad_run_arguments_named(kwargs, name, value):
    """Each refused argument is named, with the value given (noise: LSODA has no noise model)."""
    args = {"xdot_o_desired": GOAL / T_SIM, "duration": 1.0, "dt": 0.01, **kwargs}
    with pytest.raises(InputError) as err:
        thesis_example().run(**args)
    assert (err.value.name, err.value.value) == (name, value)


def test_base_estimator_of_the_wrong_size_is_named():
    with pytest.raises(InputError) as err:
        VelocityRegressionEstimator(3, GradientEstimator(4, 1.0))
    assert err.value.name == "base" and "8" in err.value.expected
