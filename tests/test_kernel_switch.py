"""The one switch between the compiled kernels and their Python references (coop_pin.kernels).

Every place that can run a kernel is driven once with the extension replaced by a recorder that
logs each of its calls by name: without the switch each place calls its kernel (so the spy can
see it), under ``coop_pin.reference(kernel)`` it calls none of that kernel, and under
``coop_pin.reference()`` or ``COOP_PIN_REFERENCE=1`` (a fresh process) nothing of the extension.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import coop_pin
from coop_pin import kernels, load_scenario
from coop_pin.control import ArmMeasurement, ArmSetpoint, ObjectCoordinator
from coop_pin.control.feedback_linearization import JointGains
from coop_pin.control.position_impedance import PositionBasedImpedance
from coop_pin.control.task_space_tracking import TaskSpaceTracking
from coop_pin.control.tasks import make_task
from coop_pin.dynamics import (
    compiled,
    constrained_dynamics,
    dynamics_derivatives,
    dynamics_derivatives_batch,
    gauss_batch,
    stacked_dynamics,
)
from coop_pin.model.arm import Arm
from coop_pin.model.impedance_params import ImpedanceParams
from coop_pin.robust import nominal_estimate
from coop_pin.robust.sweep import UncertainSet, sobol_points
from coop_pin.sim.simulator import Simulator

needs_core = pytest.mark.skipif(not all(map(kernels.compiled, kernels.KERNELS)),   # not built, or COOP_PIN_REFERENCE
                                reason="; ".join(f"{k}: {p.reason}" for k, p in kernels.status().items()))
FROM_ENV = kernels.parse_reference(os.environ.get(kernels.ENV_VAR, ""))
unswitched = pytest.mark.skipif(bool(FROM_ENV), reason=f"{kernels.ENV_VAR} switches {sorted(FROM_ENV)}")

KERNEL_CALLS = {   # kernel name -> the extension's calls that run it (a class name: its constructor)
    "gauss": {"GaussKernel.solve", "GaussKernel.solve_arms"},
    "gauss_batch": {"GaussKernel.solve_batch"},
    "derivatives": {"GaussKernel.derivatives", "GaussKernel.derivatives_arms"},
    "derivatives_batch": {"GaussKernel.derivatives_batch"},
    "step": {"step_settings", "GaussKernel.step", "GaussKernel.step_arms"},
    "lemma3": {"lemma3_terms"},
    "arm_terms": {"ArmKernel", "ArmKernel.terms"},
    "position_impedance": {"PositionImpedanceKernel", "PositionImpedanceKernel.period"},
    "coordinator": {"CoordinatorKernel", "CoordinatorKernel.setpoints"},
    "planner_knot": {"GaussKernel.knot_costs", "GaussKernel.knot_buffers", "GaussKernel.knot"},
}
RUNNERS = {call.split(".")[0] for calls in KERNEL_CALLS.values() for call in calls}   # logged by the recorder
SITE_KERNEL = {   # call site -> the kernel it may run
    "constrained_dynamics": "gauss", "stacked_dynamics": "gauss", "gauss_batch": "gauss_batch",
    "dynamics_derivatives": "derivatives", "dynamics_derivatives_batch": "derivatives_batch",
    "Simulator.step": "step", "UncertainSet.terms": "lemma3", "TaskSpaceTracking": "arm_terms",
    "PositionBasedImpedance": "position_impedance", "ObjectCoordinator": "coordinator",
    "ClosedChainActionModel": "planner_knot",
}


class Logged:
    """A kernel object whose method calls are logged as ``"Class.method"``."""

    def __init__(self, kernel, name: str, calls: list):
        self._kernel, self._name, self._calls = kernel, name, calls

    def __getattr__(self, attr):
        real = getattr(self._kernel, attr)
        if not callable(real):
            return real

        def call(*args):
            self._calls.append(f"{self._name}.{attr}")
            return real(*args)
        return call


class Recorder:
    """The extension module with every function call and kernel construction logged by name."""

    def __init__(self, extension):
        self._extension, self.calls = extension, []

    def __getattr__(self, attr):
        real = getattr(self._extension, attr)
        if attr not in RUNNERS:
            return real                                    # constants and enums: LEMMA3_TERMS, FeedForward, ...

        def call(*args):
            self.calls.append(attr)
            out = real(*args)
            return Logged(out, attr, self.calls) if isinstance(real, type) else out
        return call


@pytest.fixture(scope="module")
def recorder():
    """The recorder in place of the extension for this module's tests."""
    rec = Recorder(kernels.EXTENSION)
    with pytest.MonkeyPatch.context() as m:
        m.setattr(kernels, "EXTENSION", rec)
        m.setattr(compiled, "_core", rec)
        yield rec


def sites():
    """Call site name -> a function that runs it once on a freshly loaded dual-Panda beam (so its
    Gauss kernel is made through whatever stands for the extension now)."""
    system = load_scenario("dual_panda_beam")
    q, v = system.q0, [np.zeros(a.nv) for a in system.arms]
    tau = [np.zeros(a.nv) for a in system.arms]
    Q, V, T = (np.concatenate(x) for x in (q, v, tau))
    panda = Arm.from_robot("panda")
    uset = UncertainSet(panda, (0.0, 3.0), (0.0, 0.0, 0.05), 0.1, seed=0)
    x = sobol_points(uset.dim, 0, 8, seed=1)
    arm, q0 = system.arms[0], system.q0[0]

    def coordinator():
        c = ObjectCoordinator.from_system(system, make_task("hold", system.object_pose0))
        c.start([a.ee_pose(qi) for a, qi in zip(system.arms, q)])
        return c(0.5)

    def planner_knot():
        from coop_pin.optimal import ClosedChainActionModel
        from coop_pin.optimal.costs import Torque

        model = ClosedChainActionModel(system, [Torque(1.0, np.ones(len(Q)))])
        data = model.createData()
        model.calc(data, np.r_[Q, V], T)
        model.calcDiff(data, np.r_[Q, V], T)

    return {
        "constrained_dynamics": lambda: constrained_dynamics(system, q, v, tau),
        "stacked_dynamics": lambda: stacked_dynamics(system, Q, V, T, "gauss", None, True, None),
        "gauss_batch": lambda: gauss_batch(system, Q[None], V[None], T[None]),
        "dynamics_derivatives": lambda: dynamics_derivatives(system, q, v, tau),
        "dynamics_derivatives_batch": lambda: dynamics_derivatives_batch(system, Q[None], V[None], T[None]),
        "Simulator.step": lambda: Simulator(system, integrator="euler", project=False).step(q, v, tau, 1e-3),
        "UncertainSet.terms": lambda: uset.terms(nominal_estimate(panda), x),
        "TaskSpaceTracking": lambda: one_period(TaskSpaceTracking(arm.derived()), arm, q0),
        "PositionBasedImpedance": lambda: one_period(position_impedance(arm), arm, q0),
        "ObjectCoordinator": coordinator,
        "ClosedChainActionModel": planner_knot,
    }


def position_impedance(arm):
    return PositionBasedImpedance(arm.derived(), ImpedanceParams(), JointGains.critically_damped(1e3), 1e-3)


def one_period(controller, arm, q0, reset: bool = True):
    """Reset ``controller`` at ``q0`` (unless ``reset`` is False) and run one period at rest."""
    if reset:
        controller.reset(q0, np.zeros(arm.nv))
    sp = ArmSetpoint(arm.ee_pose(q0), np.zeros(6), np.zeros(6), np.zeros(6))
    return controller(ArmMeasurement(0.0, q0, np.zeros(arm.nv), np.zeros(6)), sp)


def calls_of(recorder, run) -> set:
    """The extension's calls while ``run()`` runs."""
    recorder.calls.clear()
    run()
    return set(recorder.calls)


def calls_per_site(recorder) -> dict:
    return {site: sorted(calls_of(recorder, run)) for site, run in sites().items()}


@needs_core
def test_every_site_runs_its_kernel_and_none_under_its_switch(recorder):
    """Without the switch each site calls its kernel; under ``reference(kernel)`` none of that
    kernel's calls (the other kernels may still run: a Python step still solves by the Gauss kernel)."""
    for site, run in sites().items():
        kernel = SITE_KERNEL[site]
        assert calls_of(recorder, run) & KERNEL_CALLS[kernel], f"{site} did not run the {kernel} kernel"
        with coop_pin.reference(kernel):
            leaked = calls_of(recorder, run) & KERNEL_CALLS[kernel]
        assert not leaked, f"{site} ran {sorted(leaked)} under reference({kernel!r})"


@needs_core
def test_reference_without_names_reaches_every_site(recorder):
    with coop_pin.reference():
        called = calls_per_site(recorder)
    assert not any(called.values()), f"kernels ran under reference(): {called}"


@needs_core
def test_reference_around_a_period_of_a_reset_controller(recorder):
    """The switch is read at each period too, not only where the kernel is made."""
    system = load_scenario("dual_panda_beam")
    arm, q0 = system.arms[0], system.q0[0]
    for controller, kernel in ((TaskSpaceTracking(arm.derived()), "arm_terms"),
                               (position_impedance(arm), "position_impedance")):
        controller.reset(q0, np.zeros(arm.nv))
        with coop_pin.reference(kernel):
            assert not calls_of(recorder, lambda c=controller: one_period(c, arm, q0, reset=False))
        assert calls_of(recorder, lambda c=controller: one_period(c, arm, q0, reset=False)) & KERNEL_CALLS[kernel]


def test_blocks_nest_and_restore_the_switch_even_on_an_error():
    before = {k: kernels.compiled(k) for k in kernels.KERNELS}
    with coop_pin.reference("gauss"):
        assert not kernels.compiled("gauss") and kernels.compiled("step") == before["step"]
        with pytest.raises(RuntimeError), coop_pin.reference():
            assert not any(kernels.compiled(k) for k in kernels.KERNELS)
            raise RuntimeError("inside")
        assert not kernels.compiled("gauss") and kernels.compiled("step") == before["step"]
        with coop_pin.reference("step"):
            assert not kernels.compiled("gauss") and not kernels.compiled("step")
        assert kernels.compiled("step") == before["step"]
    assert {k: kernels.compiled(k) for k in kernels.KERNELS} == before


def test_an_unknown_kernel_name_is_refused_naming_it_and_the_known_ones():
    before = kernels.status()
    with pytest.raises(kernels.UnknownKernelError) as err, coop_pin.reference("gauss", "gaus"):
        pass
    assert (err.value.name, err.value.value) == ("kernels", "gaus")
    assert all(name in err.value.expected for name in kernels.KERNELS)
    assert kernels.status() == before, "nothing is switched by a refused call"
    with pytest.raises(kernels.UnknownKernelError) as err:
        kernels.parse_reference("gauss, lemma_3")
    assert (err.value.name, err.value.value) == (kernels.ENV_VAR, "lemma_3")


@pytest.mark.parametrize("text, expected", [
    ("1", set(kernels.KERNELS)), ("all", set(kernels.KERNELS)), ("ALL", set(kernels.KERNELS)), ("", set()),
    ("0", set()), (" gauss , step ", {"gauss", "step"}), ("lemma3,", {"lemma3"}),
])
def test_the_environment_variable_values(text, expected):
    assert kernels.parse_reference(text) == expected


@unswitched
def test_status_says_which_path_runs_and_what_switched_it():
    built = kernels.EXTENSION is not None
    assert all(p.compiled == built and p.switched_by == "" for p in kernels.status().values())
    with coop_pin.reference("step", "coordinator"):
        now = kernels.status()
    assert {k for k, p in now.items() if p.switched_by == "reference"} >= {"step", "coordinator"}
    assert not now["step"].compiled and not now["coordinator"].compiled
    assert all(p.compiled == kernels.compiled(k) for k, p in now.items() if k not in ("step", "coordinator"))


def test_the_environment_is_read_once_at_import(monkeypatch):
    """No environment lookup per call: changing the variable later does not move the switch."""
    before = {k: kernels.compiled(k) for k in kernels.KERNELS}
    monkeypatch.setenv(kernels.ENV_VAR, "all")
    assert {k: kernels.compiled(k) for k in kernels.KERNELS} == before


def in_a_fresh_process(tmp_path, value: str, code: str) -> subprocess.CompletedProcess:
    """``code`` in a new interpreter with ``COOP_PIN_REFERENCE=value``, this coop_pin and this test
    folder importable."""
    env = dict(os.environ, **{kernels.ENV_VAR: value})
    env["PYTHONPATH"] = os.pathsep.join([str(Path(coop_pin.__file__).parents[1]), str(Path(__file__).parent),
                                         env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)


FRESH = """
import json
from coop_pin import kernels
from coop_pin.dynamics import compiled
import test_kernel_switch as t
status = {k: [p.compiled, p.switched_by] for k, p in kernels.status().items()}
called = None
if kernels.EXTENSION is not None:
    rec = t.Recorder(kernels.EXTENSION)
    kernels.EXTENSION = compiled._core = rec
    called = t.calls_per_site(rec)
print(json.dumps({"status": status, "called": called}))
"""


def test_the_environment_variable_switches_every_site_of_a_new_process(tmp_path):
    out = in_a_fresh_process(tmp_path, "1", FRESH)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.splitlines()[-1])
    assert got["status"] == {k: [False, kernels.ENV_VAR] for k in kernels.KERNELS}
    if got["called"] is not None:
        assert not any(got["called"].values()), f"kernels ran under {kernels.ENV_VAR}=1: {got['called']}"


def test_the_environment_variable_names_kernels_or_is_refused(tmp_path):
    code = ("import json\nfrom coop_pin import kernels\n"
            "print(json.dumps({k: p.compiled for k, p in kernels.status().items()}))")
    out = in_a_fresh_process(tmp_path, "gauss,lemma3", code)
    assert out.returncode == 0, out.stderr
    built = kernels.EXTENSION is not None
    assert json.loads(out.stdout) == {k: built and k not in ("gauss", "lemma3") for k in kernels.KERNELS}
    bad = in_a_fresh_process(tmp_path, "gauss,gaus", "import coop_pin")
    assert bad.returncode != 0 and "UnknownKernelError" in bad.stderr and "'gaus'" in bad.stderr
