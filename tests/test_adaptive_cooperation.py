"""Adaptive cooperation in the closed loop (Simulator plant, 1 kHz), short runs on the
dual-Panda beam: 0.3 rad / 3 cm follower bias.

Expected values: the scenario's true grasps; the non-adaptive loop with the same biased
grasps as the reference for the internal wrench; the PE gate's verdict from Propositions 2/3
(a fixed rotation axis does not excite)."""

import numpy as np
import pytest

from coop_pin import load_scenario
from coop_pin.control.tasks import make_oscillation
from coop_pin.experiments.adaptive_cooperation import biased_grasps, follower_bias, run_adaptive, settling_time
from coop_pin.model.errors import InputError

ROT_BIAS, POS_BIAS = follower_bias(1, 0.3, 0.03)                   # rad, m


@pytest.fixture(scope="module")
def beam():
    return load_scenario("robots/dual_panda_beam.toml")


def _run(system, name, T, adapt):
    task = make_oscillation(name, system.object_pose(system.q0), T)
    return run_adaptive(system, task, T, ROT_BIAS, POS_BIAS, adapt=adapt)


def test_exciting_motion_removes_the_bias_internal_wrench(beam):
    fixed, adaptive = _run(beam, "wobble", 1.5, False), _run(beam, "wobble", 1.5, True)
    late = adaptive.t >= 1.2
    assert adaptive.rotation_error[-1].max() < 1e-3 and adaptive.displacement_error[-1].max() < 1e-3
    assert fixed.internal_force[late].min() > 1.0, "the biased loop squeezes the beam"
    assert adaptive.internal_force[late].max() < 0.1 * fixed.internal_force[late].min()
    assert adaptive.internal_torque[late].max() < 0.1 * fixed.internal_torque[late].min()
    assert adaptive.orientation_error[late].max() < 0.2 * fixed.orientation_error[late].min()
    assert settling_time(adaptive.t, adaptive.rotation_error, 1e-3) < 1.2


def test_fixed_axis_withholds_updates_once_the_motion_keeps_one_axis(beam):
    """Closed-loop identifiability is that of the *actual* motion (the thesis' remark after
    (4.13)): the step into the biased setpoints at t = 0, and each correction after it, jolt the
    beam about two axes, which the gate lets through; once the swing keeps one axis (here from
    1.5 s on) nothing is updated, and the loop is no worse than the non-adaptive one."""
    fixed, adaptive = _run(beam, "swing", 2.0, False), _run(beam, "swing", 2.0, True)
    swing = adaptive.t >= 1.5
    assert adaptive.excited[~swing].any() and not adaptive.excited[swing].any()
    assert np.all(np.ptp(adaptive.rotation_error[swing], axis=0) == 0.0), "estimates frozen"
    assert np.all(np.ptp(adaptive.displacement_error[swing], axis=0) == 0.0), "estimates frozen"
    assert adaptive.internal_force[swing].max() <= fixed.internal_force[swing].max()
    assert adaptive.orientation_error[swing].max() <= fixed.orientation_error[swing].max()


def test_bias_input_named(beam):
    with pytest.raises(InputError) as e:
        biased_grasps(beam.grasps, np.zeros((2, 3)), np.zeros((1, 3)))
    assert e.value.name == "rotation_bias" and e.value.value.shape == (2, 3)
