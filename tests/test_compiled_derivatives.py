"""The compiled derivatives kernel (derivatives.hpp) against its Python reference (dynamics/derivatives.py).

The oracle is the reference, itself checked against finite differences and Pinocchio's
constraint derivatives in test_derivatives.py. The kernel gets the value from the compiled Gauss
solve (another computation of the joint terms) and the same Pinocchio derivative algorithms, so
agreement is to round-off. Skips where the extension is missing or COOP_PIN_REFERENCE switches
the kernel off.
"""

import numpy as np
import pytest

import coop_pin
from coop_pin import kernels
from coop_pin.dynamics import compiled, constrained_dynamics, dynamics_derivatives, stack_for
from coop_pin.model.errors import SingularPoseError
from test_derivatives import consistent_state, inconsistent_state

TOL = 1e-10            # max |compiled - reference| / max |reference| per partial; measured <= 3e-13
FIELDS = ("ddq", "object_acceleration", "wrenches", "ddq_dq", "ddq_dv", "ddq_dtau", "dh_dq", "dh_dv", "dh_dtau",
          "da_o_dq", "da_o_dv", "da_o_dtau")

needs_kernel = pytest.mark.skipif(not kernels.compiled("derivatives"), reason=kernels.status()["derivatives"].reason)


@needs_kernel
def test_compiled_derivatives_match_the_reference_on_every_scenario(systems):
    rng = np.random.default_rng(4)
    for name, system in sorted(systems.items()):
        for make in (consistent_state, inconsistent_state):
            for options in ({}, {"baumgarte": tuple(rng.uniform(2.0, 40.0, 2)), "object_wrench": rng.normal(size=6)}):
                q, v, tau = make(system, rng)
                got = dynamics_derivatives(system, q, v, tau, **options)
                with coop_pin.reference("derivatives"):
                    ref = dynamics_derivatives(system, q, v, tau, **options)
                for field in FIELDS:
                    a, b = getattr(got, field), getattr(ref, field)
                    err = np.abs(a - b).max() / np.abs(b).max()
                    assert err <= TOL, f"{name} {make.__name__} {sorted(options)}: {field} {err:.1e}"


@needs_kernel
def test_the_kernel_checks_sizes_and_finiteness(systems):
    system = systems["dual_panda_beam"]
    kernel = compiled.kernel_for(system, stack_for(system))
    Q = np.concatenate(system.q0)
    with pytest.raises(ValueError, match="q"):
        kernel.derivatives(Q[:-1], np.zeros(14), np.zeros(14), 0.0, 0.0, False, None)
    with pytest.raises(ValueError, match="v"):
        kernel.derivatives(Q, np.full(14, np.nan), np.zeros(14), 0.0, 0.0, False, None)


def test_a_singular_pose_raises_as_the_dynamics_do(systems):
    """Where the compiled solve flags an arm, the reference decides: the same SingularPoseError."""
    system = systems["dual_panda_beam"]
    q, v, tau = [np.zeros(7), np.zeros(7)], [np.zeros(7)] * 2, [np.zeros(7)] * 2
    with pytest.raises(SingularPoseError) as expected:
        constrained_dynamics(system, q, v, tau)
    with pytest.raises(SingularPoseError) as got:
        dynamics_derivatives(system, q, v, tau)
    assert got.value.arm == expected.value.arm
