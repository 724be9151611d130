"""The chain's wrench observer (coop_pin.control.wrench_filter): exact without noise, the two
low-passes on the two parts of the residual, and the claim of docs/estimation.md that the
internal-force floor under F/T noise is the noise fed through the force loop, which the
observer removes."""

from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lfilter

from coop_pin import load_scenario
from coop_pin.control.coordination import ObjectCoordinator
from coop_pin.control.loop import ForceTorqueSensor, holding_torques
from coop_pin.control.signals import ArmMeasurement
from coop_pin.control.task_run import LoopSettings, kernel_wrenches, run_task
from coop_pin.control.tasks import make_task
from coop_pin.control.wrench_filter import ObjectWrenchFilter
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_pinv
from coop_pin.sim.simulator import Simulator

ROOT = Path(__file__).resolve().parents[1]
DT = 1e-3
NOISE = np.array([0.5, 0.5, 0.5, 0.02, 0.02, 0.02])          # N, N m: the study's F/T noise


@pytest.fixture(scope="module")
def beam():
    return load_scenario(ROOT / "robots" / "dual_panda_beam.toml")


def _observer(beam, **kw):
    coordinator = ObjectCoordinator.from_system(beam, make_task("hold", beam.object_pose0))
    coordinator.start([arm.ee_pose(q) for arm, q in zip(beam.arms, beam.q0)])
    return coordinator, ObjectWrenchFilter([arm.derived() for arm in beam.arms], coordinator, DT, **kw)


def _moving_state(beam, seed=0):
    """The rest pose with a closure-consistent velocity (the Simulator's projection)."""
    rng = np.random.default_rng(seed)
    v = beam.project_velocity(beam.q0, [0.2 * rng.standard_normal(a.nv) for a in beam.arms])
    return beam.q0, v


def test_without_noise_and_with_the_true_model_the_reading_passes_unchanged(beam):
    """h^m of (2.47) is the plant's own constraint wrench (the Simulator's pinocchio solve, an
    independent formulation): the observer then hands the controllers the very reading."""
    coordinator, observer = _observer(beam)
    q, v = _moving_state(beam)
    held = holding_torques(beam, q, v, [sp.wrench for sp in coordinator(0.0)])
    tau = [t + 3.0 * np.sin(np.arange(len(t))) for t in held]
    h = Simulator(beam, method="pinocchio").dynamics(q, v, tau).wrenches
    out = observer([ArmMeasurement(0.0, qi, vi, hi) for qi, vi, hi in zip(q, v, h)], tau)
    assert np.abs(np.array([m.wrench for m in out]) - h).max() < 1e-8 * np.abs(h).max()


def test_the_residual_is_low_passed_by_its_two_time_constants(beam):
    """At a fixed state, readings = model + noise: the output's error is the Im(G^T) part of the
    noise through the first-order filter of ``time_constant`` plus its Ker(G) part through that of
    ``internal_time_constant`` (scipy's lfilter of the projected noise as the reference)."""
    T_ext, T_int = 0.02, 0.5
    coordinator, observer = _observer(beam, time_constant=T_ext, internal_time_constant=T_int)
    q, v = beam.q0, [np.zeros(a.nv) for a in beam.arms]
    tau = holding_torques(beam, q, v, [sp.wrench for sp in coordinator(0.0)])
    h = beam.constrained_dynamics(q, v, tau).wrenches
    G = beam.grasp_matrix(q)
    P_ext = grasp_pinv(G) @ G
    noise = np.random.default_rng(3).standard_normal((200, 12)) * np.tile(NOISE, 2)
    errors = []
    for e in noise:
        out = observer([ArmMeasurement(0.0, qi, vi, hi) for qi, vi, hi in zip(q, v, h + e.reshape(2, 6))], tau)
        errors.append(np.concatenate([m.wrench for m in out]) - h.ravel())
    parts = ((1 - np.exp(-DT / T_ext), noise @ P_ext.T), (1 - np.exp(-DT / T_int), noise @ (np.eye(12) - P_ext).T))
    ref = sum(lfilter([L], [1.0, L - 1.0], part, axis=0) for L, part in parts)
    assert np.abs(np.array(errors) - ref).max() < 1e-9


def test_bad_time_constants_are_refused(beam):
    coordinator, _ = _observer(beam)
    with pytest.raises(InputError) as err:
        ObjectWrenchFilter(beam.arms, coordinator, DT, internal_time_constant=0.0)
    assert err.value.name == "internal_time_constant"


def test_the_noise_floor_of_the_internal_force_is_the_force_loop_and_the_observer_removes_it(beam):
    """docs/estimation.md: with exact grasps the internal force under F/T noise is the noise fed
    through the impedance's force feedback. A 0.6 s hold on the projected plant: without noise
    there is no internal force, with noise it is the noise's, the observer cuts it by 8x
    (measured: 3e-14, 0.037, 0.0044 N over 0.3-0.6 s; its long Ker(G) time constant has barely
    begun to pass noise)."""
    task = make_task("hold", beam.object_pose0)

    def internal_force(noise, observe):
        coordinator = ObjectCoordinator.from_system(beam, task)
        observer = ObjectWrenchFilter([a.derived() for a in beam.arms], coordinator, DT) if observe else None
        run = run_task(beam, task, 0.6, LoopSettings(project=True), coordinator=coordinator, wrench_filter=observer,
                       sensor=ForceTorqueSensor(noise_std=noise * NOISE, seed=1))
        f = np.linalg.norm(kernel_wrenches(beam, run)[:, :, :3], axis=2).max(1)
        return f[run.trajectory.t >= 0.3].mean()

    quiet, noisy, observed = internal_force(0.0, False), internal_force(1.0, False), internal_force(1.0, True)
    assert noisy > 10 * quiet, (quiet, noisy)
    assert observed < 0.25 * noisy, (noisy, observed)
