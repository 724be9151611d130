"""Does the exported MuJoCo model have coop_pin's dynamics? Compare at random states, refuse if not.

At each sampled state MuJoCo's joint-space inertia (``mj_fullM`` of ``qM``), its bias forces
``qfrc_bias`` and its EE sites are compared with Pinocchio's ``Lambda_i(q_i)``,
``Gamma_i(q_i, v_i)`` (2.4) and ``wMee_i`` (2.1), and the object's block with the free rigid
body of (2.24)-(2.26) in MuJoCo's free-joint coordinates (linear velocity in world axes,
angular velocity in object axes): ``M = diag(m_o I_3, I_o)``,
``bias = [-m_o g; w x I_o w]``. The welds play no part (M and bias do not depend on them).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin
from scipy.linalg import block_diag

from coop_pin.interop.mujoco.export import MujocoExport, MujocoSettings, compile_export
from coop_pin.model.errors import ModelMismatchError
from coop_pin.model.files import atomic_write
from coop_pin.model.ik import random_configuration

MODEL_TOL = 1e-10   # largest admissible difference: N m s^2/rad (M), N m (bias), m and rad (EE poses)


@dataclass(frozen=True)
class ModelCheck:
    """Largest differences MuJoCo - coop_pin over the sampled states (absolute, SI units).

    Attributes
    ----------
    inertia : float       max |M_mj - M_pin| entry
    bias : float          max |qfrc_bias - [Gamma_i; object bias]| entry
    ee_pose : float       max over arms of ||p_site - p_ee|| + ||log3(R_site^T R_ee)||
    samples : int
    """

    inertia: float
    bias: float
    ee_pose: float
    samples: int

    def worst(self) -> tuple[str, float]:
        """The quantity with the largest difference and that difference."""
        return max((("M(q)", self.inertia), ("bias forces", self.bias), ("EE poses", self.ee_pose)),
                   key=lambda x: x[1])


def check_export(system, export: MujocoExport, samples: int = 5, seed: int = 0) -> ModelCheck:
    """Compare ``export`` with ``system`` at ``samples`` random states (joints uniform in their
    limits, :func:`coop_pin.model.ik.random_configuration`; velocities ~ N(0, 1) rad/s; a random
    object pose and twist)."""
    rng = np.random.default_rng(seed)
    model, data = export.model, mujoco.MjData(export.model)
    err = np.zeros(3)
    for _ in range(samples):
        q = [random_configuration(a, rng) for a in system.arms]
        v = [rng.standard_normal(a.nv) for a in system.arms]
        for arm_q, arm_v, sq, sv in zip(q, v, export.qpos_arms, export.dof_arms):
            data.qpos[sq], data.qvel[sv] = arm_q, arm_v
        data.qpos[export.qpos_object] = np.r_[rng.standard_normal(3), _unit(rng.standard_normal(4))]
        data.qvel[export.dof_object] = rng.standard_normal(6)
        mujoco.mj_forward(model, data)
        err = np.maximum(err, _differences(system, export, data, q, v))
    return ModelCheck(float(err[0]), float(err[1]), float(err[2]), int(samples))


def _differences(system, export: MujocoExport, data: mujoco.MjData, q, v) -> np.ndarray:
    """[inertia, bias, EE pose] differences at one state already in ``data``."""
    model = export.model
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    obj = system.object
    w = data.qvel[export.dof_object][3:]
    M_ref = block_diag(*[a.joint_inertia(qi) for a, qi in zip(system.arms, q)],
                       obj.spatial_inertia(np.eye(3)))             # the free body's twist is in object axes
    bias_ref = np.concatenate([a.nonlinear_effects(qi, vi) for a, qi, vi in zip(system.arms, q, v)]
                              + [-obj.mass * np.asarray(system.gravity, float), np.cross(w, obj.inertia @ w)])
    order = np.concatenate([np.arange(model.nv)[s] for s in export.dof_arms + [export.dof_object]])
    pose = 0.0
    for arm, qi, site in zip(system.arms, q, export.ee_sites):
        wMee = arm.ee_pose(qi)
        R = data.site_xmat[site].reshape(3, 3)
        pose = max(pose, np.linalg.norm(data.site_xpos[site] - wMee.translation)
                   + np.linalg.norm(pin.log3(R.T @ wMee.rotation)))
    return np.array([np.abs(M[np.ix_(order, order)] - M_ref).max(),
                     np.abs(data.qfrc_bias[order] - bias_ref).max(), pose])


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x)


def export_checked(system, settings: MujocoSettings | None = None, visuals: bool = True, samples: int = 5,
                   tol: float = MODEL_TOL) -> MujocoExport:
    """:func:`~coop_pin.interop.mujoco.export.compile_export`, refused unless :func:`check_export` passes.

    Raises
    ------
    ModelMismatchError
        Naming the quantity (``"M(q)"``, ``"bias forces"``, ``"EE poses"``) whose largest
        difference exceeds ``tol``.
    """
    export = compile_export(system, settings, visuals)
    quantity, error = check_export(system, export, samples).worst()
    if not error <= tol:
        raise ModelMismatchError(quantity, error, tol)
    return export


def write_mjcf(system, path, settings: MujocoSettings | None = None, visuals: bool = True) -> MujocoExport:
    """Export ``system``, check it (:func:`export_checked`), check the MJCF text reloaded from
    disk the same way, and write it to ``path`` atomically (the folder must exist).

    Meshes are written inline (vertex and face arrays), so the file stands alone.

    Raises
    ------
    ModelMismatchError
        If the compiled export or the model MuJoCo reloads from the written text differs.
    """
    export = export_checked(system, settings, visuals)
    reloaded = dataclasses.replace(export, model=mujoco.MjModel.from_xml_string(export.xml))
    quantity, error = check_export(system, reloaded).worst()
    if not error <= MODEL_TOL:
        raise ModelMismatchError(quantity + " (MJCF reloaded)", error, MODEL_TOL)
    atomic_write(path, lambda f: f.write(export.xml), binary=False, shared=True)
    return export
