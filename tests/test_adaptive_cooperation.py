"""Adaptive cooperation in the closed loop (Simulator plant, 1 kHz), short runs on the
dual-Panda beam: 0.3 rad / 3 cm follower bias, the default start (setpoints blended from the
measured poses over START_BLEND s, estimator started when the blend ends).

Expected values: the scenario's true grasps; the non-adaptive loop with the same biased
grasps as the reference for the internal wrench; the PE gate's verdict from Propositions 2/3
(a fixed rotation axis does not excite)."""

import numpy as np
import pytest

from coop_pin import load_scenario
from coop_pin.control.tasks import make_oscillation
from coop_pin.experiments.adaptive_cooperation import (
    START_BLEND,
    biased_grasps,
    follower_bias,
    run_adaptive,
    settling_time,
)
from coop_pin.model.errors import InputError

ROT_BIAS, POS_BIAS = follower_bias(1, 0.3, 0.03)                   # rad, m


@pytest.fixture(scope="module")
def beam():
    return load_scenario("robots/dual_panda_beam.toml")


def _run(system, name, T, adapt, **kw):
    task = make_oscillation(name, system.object_pose(system.q0), T)
    return run_adaptive(system, task, T, ROT_BIAS, POS_BIAS, adapt=adapt, **kw)


def test_exciting_motion_removes_the_bias_internal_wrench(beam):
    T = START_BLEND + 1.5
    fixed, adaptive = _run(beam, "wobble", T, False), _run(beam, "wobble", T, True)
    late = adaptive.t >= T - 0.3                 # measured on this 2.5 s run: the value after each check
    assert adaptive.rotation_error[-1].max() < 1e-3 and adaptive.displacement_error[-1].max() < 1e-3  # 2.4e-4, 2.9e-4
    assert fixed.internal_force[late].min() > 1.0, "the biased loop squeezes the beam"                # 3.5 N
    assert adaptive.internal_force[late].max() < 0.1 * fixed.internal_force[late].min()                # 0.012 x
    assert adaptive.internal_torque[late].max() < 0.1 * fixed.internal_torque[late].min()              # 0.0064 x
    assert adaptive.orientation_error[late].max() < 0.2 * fixed.orientation_error[late].min()          # 0.034 x
    assert settling_time(adaptive.t, adaptive.rotation_error, 1e-3) < T - 0.3                           # 1.59 s
    assert not adaptive.excited[adaptive.t < START_BLEND].any(), "the estimator starts after the blend"


def test_estimates_pulled_toward_the_measured_closure_do_not_follow_the_drift(beam):
    """On the Baumgarte plant the twists violate the closure (the estimates of the run above end at
    2.4e-4 rad, 2.9e-4 m); pulled toward the relative EE poses the encoders give (10 ms), they stay
    at the level of the closure itself (about 1.5e-5) through the estimator's updates."""
    T = START_BLEND + 0.8
    run = _run(beam, "wobble", T, True, closure_time_constant=0.01)
    updating = run.t >= 1.6                                              # the PE gate opens at 1.5 s
    assert run.excited[updating].any(), "the estimator never updated"
    assert run.rotation_error[updating].max() < 5e-5 and run.displacement_error[updating].max() < 5e-5


def test_fixed_axis_withholds_every_update_with_the_blended_start(beam):
    """Propositions 2/3: a rotation about a fixed axis does not excite. With the blended start
    the actual beam motion keeps the swing's axis, the gate lets no period through, and the
    adaptive loop is the non-adaptive one to the last bit."""
    T = START_BLEND + 1.0
    fixed, adaptive = _run(beam, "swing", T, False), _run(beam, "swing", T, True)
    assert not adaptive.excited.any()
    assert np.all(adaptive.rotation_error == adaptive.rotation_error[0]), "estimates frozen at the bias"
    assert np.all(adaptive.displacement_error == adaptive.displacement_error[0]), "estimates frozen at the bias"
    assert np.array_equal(adaptive.internal_force, fixed.internal_force)
    assert np.array_equal(adaptive.orientation_error, fixed.orientation_error)


def test_step_start_jolts_the_beam_into_updates(beam):
    """Without the blend the step into the biased setpoints at t = 0 moves the beam about two
    axes and the gate lets those periods through: the *actual* motion excites (the thesis'
    remark after (4.13)), which is why the blended start exists."""
    assert _run(beam, "swing", 1.0, True, blend=0.0).excited.any()


def test_bias_input_named(beam):
    with pytest.raises(InputError) as e:
        biased_grasps(beam.grasps, np.zeros((2, 3)), np.zeros((1, 3)))
    assert e.value.name == "rotation_bias" and e.value.value.shape == (2, 3)
    with pytest.raises(InputError) as e:
        _run(beam, "wobble", 0.1, True, closure_time_constant=0.0)
    assert e.value.name == "closure_time_constant"
