"""The identification job: Section 3.4.1's push of the held object, and the grey-box fit of its
apparent impedance (:mod:`coop_pin.analysis.identification`) from a noisy record.

One job = :func:`coop_pin.experiments.arm_push.push_arms` on the scenario (its arms under the
position-based impedance controllers, joint PD gain ``kp``) with a push from
:func:`~coop_pin.analysis.identification.push_disturbance`, then the fit of (3.53) to the x
channel (``fit = "translation"``) or of the decoupled (3.83) with the structure of (3.59) to
all six (``fit = "decoupled"``). The record the fit sees carries Gaussian noise: the handle
F/T sensor on the push wrench and motion capture on the pose error; the wrist F/T sensors
read by the controllers carry their own.
"""

from __future__ import annotations

import numpy as np

from coop_pin.analysis.identification import fit_object_impedance, fit_second_order, push_disturbance
from coop_pin.control.loop import ForceTorqueSensor
from coop_pin.control.task_run import LoopSettings
from coop_pin.experiments.arm_push import push_arms
from coop_pin.model.errors import DriftError

#: Fitted quantities: kg, N s/m, N/m (kg m^2, N m s/rad, N m/rad for rotations); mse in m^2 / rad^2.
FITTED = ("mass", "damping", "stiffness", "mse")


def identification_shapes(fit: str) -> dict[str, tuple]:
    """Result shapes: scalars for (3.53); ``(4,)`` = translation, rotations about x, y, z for (3.59)."""
    return {name: () if fit == "translation" else (4,) for name in FITTED}


def identification_job(p: dict, system) -> tuple[dict, str]:
    """One push of ``system`` and the fit of its record; results :data:`FITTED`, and a note.

    Draws from ``default_rng(rng_seed)`` in this order: the push's seed, the wrist sensors'
    seed, then the record noise (wrench ``[wrench_noise_force] * 3 + [wrench_noise_torque] * 3``,
    N / N m; pose ``[pose_noise_position] * 3 + [pose_noise_orientation] * 3``, m / rad). A
    closed loop that diverges (``DriftError``) gives NaN results and its reason as the note.
    """
    rng = np.random.default_rng(p["rng_seed"])
    dt = 1.0 / p["rate"]
    axes = [0] if p["fit"] == "translation" else range(6)
    W = push_disturbance(p["duration"], dt, p["push_force"], p["push_torque"], seed=int(rng.integers(2**31)),
                         cutoff_hz=p["cutoff_hz"], axes=axes)
    std = np.repeat([p["sensor_noise_force"], p["sensor_noise_torque"]], 3)
    sensor = ForceTorqueSensor(noise_std=std, seed=int(rng.integers(2**31)))
    try:
        rec = push_arms(system, W, p["rate"], LoopSettings(kp=p["kp"]), sensor=sensor)
    except DriftError as e:
        nan = {k: np.full(s, np.nan) for k, s in identification_shapes(p["fit"]).items()}
        return nan, f"{type(e).__name__}: {e}"
    w = rec.wrench + rng.normal(size=rec.wrench.shape) * np.repeat(
        [p["wrench_noise_force"], p["wrench_noise_torque"]], 3)
    e = rec.pose_error + rng.normal(size=rec.pose_error.shape) * np.repeat(
        [p["pose_noise_position"], p["pose_noise_orientation"]], 3)
    if p["fit"] == "translation":
        fits = [fit_second_order(rec.t, w[:, 0], e[:, 0])]
    else:
        f = fit_object_impedance(rec.t, w, e)
        fits = [f.translation, *f.rotation]
    out = {name: np.array([getattr(f, name) for f in fits], dtype=np.float64) for name in FITTED}
    return ({k: v[0] for k, v in out.items()} if p["fit"] == "translation" else out), ""
