"""The plan file: a :class:`~coop_pin.optimal.problem.Plan` as ``.npz`` arrays and JSON metadata
(no pickles), embedding its scenario as a trajectory file does
(:func:`coop_pin.sim.trajectory.scenario_meta`).

Arrays: ``t`` (K + 1,), ``q``, ``v`` (K + 1, nv), ``tau`` (K, nv), ``object_pose`` (K + 1, 7);
``meta``: a JSON string with the scenario, the task, the weights and ``report`` (the
:class:`~coop_pin.optimal.problem.SolveReport`).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from coop_pin.model.errors import FileFormatError, InputError
from coop_pin.model.files import atomic_write
from coop_pin.optimal.problem import Plan, SolveReport

ARRAYS = ("t", "q", "v", "tau", "object_pose")
EXPECTED = "a coop_pin plan .npz (save_plan) with arrays t, q, v, tau, object_pose and meta"


def save_plan(plan: Plan, path) -> Path:
    """Write ``plan`` to ``path`` (.npz) atomically (:func:`coop_pin.model.files.atomic_write`)."""
    meta = {**plan.meta, "report": asdict(plan.report)}
    arrays = {k: getattr(plan, k) for k in ARRAYS}
    return atomic_write(path, lambda f: np.savez(f, meta=np.array(json.dumps(meta)), **arrays), shared=True)


def load_plan(path) -> Plan:
    """Read a file written by :func:`save_plan`.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    FileFormatError
        If it is not an ``.npz`` archive of :data:`ARRAYS` and ``meta`` with a report, or the
        arrays' shapes disagree.
    """
    path = Path(path)
    try:
        z = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise
    except (OSError, ValueError, EOFError):
        raise FileFormatError(path, "not an .npz archive", EXPECTED) from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise FileFormatError(path, "a single .npy array, not an .npz archive", EXPECTED)
    with z:
        missing = [k for k in ARRAYS + ("meta",) if k not in z.files]
        if missing:
            raise FileFormatError(path, f"missing arrays {missing}", EXPECTED)
        arrays = {k: z[k] for k in ARRAYS}
        try:
            meta = json.loads(str(z["meta"]))
            report = SolveReport(**meta.pop("report"))
        except (ValueError, KeyError, TypeError):
            raise FileFormatError(path, "meta is not the JSON of a plan with its report", EXPECTED) from None
    _check_shapes(path, arrays)
    return Plan(report=report, meta=meta, **arrays)


def _check_shapes(path, a) -> None:
    K1 = len(a["t"]) if a["t"].ndim == 1 else -1
    nv = a["q"].shape[1] if a["q"].ndim == 2 else -1
    expected = {"q": (K1, nv), "v": (K1, nv), "tau": (K1 - 1, nv), "object_pose": (K1, 7)}
    bad = [f"{k} {a[k].shape} != {s}" for k, s in expected.items() if a[k].shape != s or K1 < 2 or nv < 1]
    if bad:
        raise FileFormatError(path, "inconsistent plan arrays: " + "; ".join(bad),
                              "t (K + 1,), q and v (K + 1, nv), tau (K, nv), object_pose (K + 1, 7)")


def plan_trajectory(system, plan: Plan, source="the system"):
    """The plan as a :class:`~coop_pin.sim.trajectory.Trajectory` of its knots (for playback):
    per-arm padded ``q, v``, the object's pose and twist, the EE wrenches of Gauss (2.47) under
    the knot's torques (the last knot's under the last torques) and the closure residuals.

    Raises
    ------
    InputError
        ``name`` = ``source`` when ``system``'s arms are not the plan's (:func:`check_plan_system`).
    """
    check_plan_system(plan, system, source)
    from coop_pin.sim.simulator import grasp_residuals
    from coop_pin.sim.trajectory import Trajectory, pad_arms

    split = np.cumsum([arm.nv for arm in system.arms])[:-1]
    rows = []
    for k in range(len(plan.t)):
        q, v = np.split(plan.q[k], split), np.split(plan.v[k], split)
        d = system.constrained_dynamics(q, v, np.split(plan.tau[min(k, len(plan.tau) - 1)], split))
        rows.append((pad_arms(q), pad_arms(v), system.object_twist(q, v), d.wrenches, *grasp_residuals(system, q, v),
                     d.object_wrench))
    q, v, twist, h, res, vres, h_o = (np.array(c) for c in zip(*rows))
    return Trajectory(plan.t, q, v, plan.object_pose, twist, h, res, vres, h_o, meta=dict(plan.meta))


def check_plan_system(plan: Plan, system, source) -> None:
    """Refuse a ``system`` whose arms (registry names, stacked joint count) are not the plan's.

    Raises
    ------
    InputError
        ``name`` = ``source``, ``value`` = the system's robot names.
    """
    from coop_pin.sim.trajectory import robot_names

    names, nv = robot_names(system), sum(arm.nv for arm in system.arms)
    recorded = plan.meta.get("robots")
    if (recorded is not None and list(recorded) != names) or plan.q.shape[1] != nv:
        raise InputError(str(source), names, f"a scenario with the plan's arms {recorded} ({plan.q.shape[1]} joints), "
                         f"not {nv} joints")
