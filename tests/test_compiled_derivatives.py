"""The compiled derivatives kernels (derivatives.hpp: one state, a batch) against the Python reference.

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
from coop_pin.dynamics import (
    compiled,
    constrained_dynamics,
    dynamics_derivatives,
    dynamics_derivatives_batch,
    stack_for,
)
from coop_pin.model.errors import InputError, SingularPoseError
from test_derivatives import consistent_state, inconsistent_state

TOL = 1e-10            # max |compiled - reference| / max |reference| per partial; measured <= 7e-13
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


def batch_states(system, rng, B=6):
    """Stacked (B, nv) states, half of them off the closure."""
    states = [(consistent_state if k % 2 else inconsistent_state)(system, rng) for k in range(B)]
    return [np.array([np.concatenate(s[j]) for s in states]) for j in range(3)]


@pytest.mark.parametrize("threads", [1, 2])
def test_the_batch_is_the_single_call_row_by_row(systems, threads):
    """Compiled or not, on the mixed 7/6-joint beam, with Baumgarte gains and one object wrench per row."""
    system = systems["panda_ur5_beam"]
    rng = np.random.default_rng(5)
    Q, V, T = batch_states(system, rng)
    W = rng.normal(size=(len(Q), 6))
    got = dynamics_derivatives_batch(system, Q, V, T, baumgarte=(4.0, 25.0), object_wrench=W, threads=threads)
    split = np.cumsum([a.nv for a in system.arms])[:-1]
    for k in range(len(Q)):
        with coop_pin.reference("derivatives"):
            ref = dynamics_derivatives(system, np.split(Q[k], split), np.split(V[k], split), np.split(T[k], split),
                                       baumgarte=(4.0, 25.0), object_wrench=W[k])
        for field in FIELDS:
            a, b = getattr(got, field)[k], getattr(ref, field)
            assert np.abs(a - b).max() <= TOL * np.abs(b).max(), f"row {k}: {field}"


def test_a_singular_row_of_the_batch_raises_and_bad_threads_are_refused(systems):
    system = systems["dual_panda_beam"]
    Q = np.vstack([np.concatenate(system.q0), np.zeros(14)])
    with pytest.raises(SingularPoseError):
        dynamics_derivatives_batch(system, Q, np.zeros_like(Q), np.zeros_like(Q))
    with pytest.raises(InputError) as err:
        dynamics_derivatives_batch(system, Q, np.zeros_like(Q), np.zeros_like(Q), threads=0)
    assert err.value.name == "threads"
