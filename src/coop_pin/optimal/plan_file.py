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

from coop_pin.model.errors import FileFormatError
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
