"""The same closed-loop experiment on coop_pin's exact closed chain and on MuJoCo's soft welds.

Each plant runs the very same loop (:func:`coop_pin.control.loop.run_closed_loop`): one
controller per arm (:func:`coop_pin.control.task_run.make_controllers`) that sees only its arm's
q, v and F/T reading, and one coordinator (with an optional internal wrench command z (3.84),
e.g. the 10 N squeeze of Theorem 8). coop_pin's plant is the :class:`~coop_pin.sim.simulator.Simulator`
of the loop settings; MuJoCo's is :class:`~coop_pin.interop.mujoco.plant.MujocoPlant` for each
weld preset (:data:`~coop_pin.interop.mujoco.export.PRESETS`) and integrator.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from coop_pin.control.coordination import ObjectCoordinator
from coop_pin.control.loop import LoopResult, run_closed_loop
from coop_pin.control.task_run import LoopSettings, RunSummary, make_controllers, summarize
from coop_pin.experiments.internal_wrenches import definition1_internal_wrenches
from coop_pin.interop.mujoco.export import INTEGRATORS, PRESETS
from coop_pin.interop.mujoco.plant import MujocoPlant
from coop_pin.model import checks as check


@dataclass(frozen=True)
class PlantRun:
    """One plant's run of the experiment.

    Attributes
    ----------
    plant : str
        ``"coop_pin"`` or ``"mujoco <preset> <integrator>"``.
    result : LoopResult
    summary : RunSummary
        Object pose errors, Ker(G) internal wrench, closure residual of the arms, timings.
    internal_wrench_peak : float
        Largest component of the internal wrench of Definition 1 (3.10), N or N m.
    weld_drift : ndarray, shape (steps, 2)
        MuJoCo: largest weld drift over the welds after each plant step, m and rad; coop_pin:
        its closure residual at the recorded samples (m and rad mixed) in both columns.
    """

    plant: str
    result: LoopResult
    summary: RunSummary
    internal_wrench_peak: float
    weld_drift: np.ndarray


def run_both(system, task, duration: float, settings: LoopSettings | None = None, z=None,
             presets=tuple(PRESETS), integrators=INTEGRATORS, record_every: int = 10) -> list[PlantRun]:
    """Run ``task`` for ``duration`` s on coop_pin's plant, then on MuJoCo for every preset and
    integrator; from rest at ``system.q0``.

    Raises
    ------
    InputError
        Before any run: bad loop settings, ``name="presets"`` / ``"integrators"`` for a name
        not known.
    """
    settings = LoopSettings() if settings is None else settings
    settings.check(duration)
    for name in presets:
        check.one_of("presets", name, tuple(PRESETS))
    for name in integrators:
        check.one_of("integrators", name, INTEGRATORS)
    runs = [_run(system, task, duration, settings, z, record_every, "coop_pin", settings.simulator(system))]
    for preset in presets:
        for integrator in integrators:
            plant = MujocoPlant(system, dataclasses.replace(PRESETS[preset], integrator=integrator))
            runs.append(_run(system, task, duration, settings, z, record_every, f"mujoco {preset} {integrator}", plant))
    return runs


def _run(system, task, duration, settings, z, record_every, name, plant) -> PlantRun:
    coordinator = ObjectCoordinator.from_system(system, task, z=z)
    result = run_closed_loop(system, coordinator, make_controllers(system, settings), duration, rate=settings.rate,
                             substeps=settings.substeps, simulator=plant, record_every=record_every)
    h310 = definition1_internal_wrenches(system, result, coordinator, settings.impedance)
    if isinstance(plant, MujocoPlant):
        drift = np.array(plant.drift).max(axis=1)
    else:
        drift = np.repeat(result.trajectory.residual[:, None], 2, axis=1)
    return PlantRun(name, result, summarize(system, result), float(np.abs(h310).max()), drift)


def table(runs: list[PlantRun]) -> str:
    """A plain-text table of the runs' headline numbers, one line per plant."""
    head = (f"{'plant':28s} {'pos err mm':>10s} {'rot err mrad':>12s} {'Ker(G) N':>9s} {'(3.10) N':>9s} "
            f"{'drift mm':>9s} {'drift mrad':>10s} {'wall s':>7s}")
    lines = [head]
    for r in runs:
        s, drift = r.summary, 1e3 * r.weld_drift.max(axis=0)
        lines.append(f"{r.plant:28s} {1e3 * s.position_error_peak:10.3f} {1e3 * s.orientation_error_peak:12.3f} "
                     f"{s.internal_force_peak:9.3f} {r.internal_wrench_peak:9.3f} {drift[0]:9.4f} {drift[1]:10.4f} "
                     f"{s.wall_time:7.2f}")
    return "\n".join(lines)
