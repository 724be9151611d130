"""The jobs of a campaign: a closed-loop run, an identification push or a Lemma 3 sweep chunk,
rebuilt from plain data.

A job receives its parameters (:meth:`CampaignSpec.job_params`, TOML types only) and returns
a dict of float arrays whose shapes :func:`result_shapes` fixes. Workers rebuild the systems
from the parameters (scenario file, robot name); nothing Pinocchio-made crosses the wire. A
rebuilt system is kept per process (:func:`functools.lru_cache`), keyed by the parameters it
depends on.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from coop_pin.control.coordination import ObjectCoordinator
from coop_pin.control.loop import ForceTorqueSensor
from coop_pin.control.task_run import LoopSettings, run_task, summarize
from coop_pin.control.tasks import make_task
from coop_pin.dynamics.system import load_scenario
from coop_pin.model.arm import Arm
from coop_pin.model.errors import DriftError, FileFormatError, UnreachableTaskError
from coop_pin.model.perturbation import perturbed_arm, perturbed_object, with_object
from coop_pin.robust.model_errors import TERM_NAMES
from coop_pin.robust.sweep import UncertainSet, chunk_record
from coop_pin.robust.uncertain_models import DiagonalEstimate, nominal_estimate, payload_estimate

from .identification import identification_job, identification_shapes
from .spec import CampaignSpec, file_digest

#: Summary metrics of a closed-loop job (maxima over the run; m, rad, N, N m; success 0 or 1).
METRICS = ("position_error_peak", "position_error_final", "orientation_error_peak", "orientation_error_final",
           "internal_force_peak", "internal_torque_peak", "residual_peak", "success")
RECORD_EVERY = 10  # control instants between recorded samples of a closed-loop job


def result_shapes(spec: CampaignSpec) -> dict[str, tuple]:
    """Shape of each result array of one job of ``spec``."""
    if spec.kind == "closed_loop":
        return {name: () for name in METRICS}
    s = spec.settings
    if spec.kind == "identification":
        return identification_shapes(s["fit"])
    dim = lemma3_setup(s["robot"], tuple(s["payload"]), tuple(s["payload_com"]), s["link_error"], s["link_seed"],
                       s["velocity_fraction"], s["estimate"], s["estimate_c"])[0].dim
    shapes = {name: (s["chunk"],) for name in TERM_NAMES}
    shapes.update({f"top_{name}_x": (s["top_k"], dim) for name in TERM_NAMES})
    return shapes


def run_job(kind: str, params: dict) -> tuple[dict, str]:
    """Run one job: its result arrays and a note (``""``, or why a closed-loop run failed physically)."""
    if kind == "identification":
        return identification_job(params, scenario_system(params["scenario"], params["scenario_sha256"]))
    return closed_loop_job(params) if kind == "closed_loop" else (lemma3_job(params), "")


def closed_loop_job(p: dict) -> tuple[dict, str]:
    """One closed-loop run with the job's model errors; its :data:`METRICS`.

    The true object carries an unknown ``payload_mass`` (kg, spread like its own mass: mass and
    inertia scaled by ``(m_o + payload_mass) / m_o``, :func:`~coop_pin.model.perturbation.perturbed_object`).
    The coordinator believes grasp translations ``^o r_i`` displaced by ``grasp_bias_position``
    (m) along a random unit vector per arm, grasp orientations ``oR_i_hat = exp(S(theta a_i)) oR_i`` turned by ``theta =
    grasp_bias_orientation`` (rad) about ``a_i`` (object axes: a random unit vector per arm, or
    the named axis ``grasp_bias_axis``), and the scenario's object with mass
    ``m_o + payload_error`` (kg, inertia scaled alike); the controllers' arm models have link
    masses scaled by ``1 + link_mass_error``; the wrist sensors add N(0, std^2) noise. A run that drifts off the
    constraint manifold or leaves the arms' reach counts as unsuccessful (metrics NaN).
    With ``setpoints = "estimates"`` the coordinator builds its setpoints from the estimates
    (``anchor=False``, ``wMee_i^d = wMo^d oMee_i_hat``, blended in over ``blend`` s), so the
    orientation bias enters the desired EE poses and the internal wrench; ``"measured"``
    anchors them at the measured EE poses (orientations unused; the spec refuses a bias then).
    """
    nominal = scenario_system(p["scenario"], p["scenario_sha256"])
    system = nominal if p["payload_mass"] == 0.0 else with_object(
        nominal, perturbed_object(nominal.object, p["payload_mass"], "payload_mass"))
    rng = np.random.default_rng(p["rng_seed"])
    task = make_task(p["task"], system.object_pose0, T=p["motion_time"])
    grasps = _rotated(_biased(system.grasps, p, rng), p)
    mode = {} if p["setpoints"] == "measured" else {"anchor": False, "blend": p["blend"]}
    coordinator = ObjectCoordinator.from_system(system, task, grasps=grasps,
                                                obj=perturbed_object(nominal.object, p["payload_error"],
                                                                     "payload_error"), **mode)
    models = None if p["link_mass_error"] == 0.0 else [
        perturbed_arm(arm, mass_scale=1.0 + p["link_mass_error"]) for arm in system.arms]
    std = np.repeat([p["sensor_noise_force"], p["sensor_noise_torque"]], 3)
    sensor = ForceTorqueSensor(noise_std=std, seed=int(rng.integers(2**31)))
    settings = LoopSettings(rate=p["rate"], controller=p["controller"], kp=p["kp"])
    try:
        result = run_task(system, task, p["duration"], settings, coordinator=coordinator, models=models,
                          sensor=sensor, record_every=RECORD_EVERY)
    except (DriftError, UnreachableTaskError) as e:
        return {**{name: np.nan for name in METRICS}, "success": 0.0}, f"{type(e).__name__}: {e}"
    s = summarize(system, result)
    out = {name: getattr(s, name) for name in METRICS[:-1]}
    out["success"] = float(s.position_error_final <= p["success_tolerance"])
    return {k: np.float64(v) for k, v in out.items()}, ""


def _biased(grasps, p: dict, rng: np.random.Generator) -> list:
    out = []
    for g in grasps:
        d = rng.standard_normal(3)
        b = g.copy()
        b.translation = g.translation + p["grasp_bias_position"] * d / np.linalg.norm(d)
        out.append(b)
    return out


def _rotated(grasps, p: dict) -> list:
    """``grasps`` with ``oR_i`` turned by ``grasp_bias_orientation`` rad about each arm's axis
    (object axes). Random axes come from their own stream, ``SeedSequence([rng_seed, 1])``, so
    the job's other draws (bias directions, sensor noise) do not depend on this parameter."""
    theta = p["grasp_bias_orientation"]
    if theta == 0.0:
        return grasps
    if p["grasp_bias_axis"] == "random":
        axes = np.random.default_rng(np.random.SeedSequence([p["rng_seed"], 1])).standard_normal((len(grasps), 3))
    else:
        axes = np.tile(np.eye(3)["xyz".index(p["grasp_bias_axis"])], (len(grasps), 1))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return [pin.SE3(pin.exp3(theta * a) @ g.rotation, g.translation.copy()) for g, a in zip(grasps, axes)]


@lru_cache(maxsize=8)
def scenario_system(path: str, sha256: str):
    """The scenario at ``path``, once per process; refused if the file changed since the spec was read."""
    if file_digest(path) != sha256:
        raise FileFormatError(path, "the scenario file changed since the campaign was created",
                              f"the file with SHA-256 {sha256}")
    return load_scenario(path)


def lemma3_job(p: dict) -> dict:
    """One Sobol chunk of the Lemma 3 sweep (:func:`coop_pin.robust.sweep.chunk_record`), NaN-padded to ``chunk``."""
    uset, est = lemma3_setup(p["robot"], tuple(p["payload"]), tuple(p["payload_com"]), p["link_error"],
                             p["link_seed"], p["velocity_fraction"], p["estimate"], p["estimate_c"])
    rec = chunk_record(uset, est, p["start"], p["count"], p["sobol_seed"], p["top_k"])
    for name in TERM_NAMES:
        rec[name] = np.concatenate([rec[name], np.full(p["chunk"] - p["count"], np.nan)])
        top = rec[f"top_{name}_x"]
        rec[f"top_{name}_x"] = np.vstack([top, np.full((p["top_k"] - len(top), top.shape[1]), np.nan)])
    return rec


@lru_cache(maxsize=8)
def lemma3_setup(robot: str, payload: tuple, com: tuple, link_error: float, link_seed: int,
                 velocity_fraction: float, estimate: str, c: float):
    """The :class:`UncertainSet` and the estimate design of a Lemma 3 sweep, once per process."""
    arm = Arm.from_robot(robot)
    uset = UncertainSet(arm, payload, com, link_error, seed=link_seed, velocity_fraction=velocity_fraction)
    if estimate == "nominal":
        return uset, nominal_estimate(arm)
    if estimate == "payload":
        return uset, payload_estimate(arm, uset.payload_range, uset.payload_com)
    return uset, DiagonalEstimate(c, gamma_arm=arm)
