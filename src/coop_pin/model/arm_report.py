"""What a user needs to know about an arm from a URDF before using it (``coop-pin check-arm``).

:func:`arm_report` loads the arm the way a scenario's ``[[arms]]`` table does
(:meth:`coop_pin.model.arm.Arm.from_urdf`, serial chain, EE downstream of the last joint) and
returns its joint count, limits (and which the URDF leaves out), masses, the EE frame's chain,
and sigma_min(J) and cond(M^Lambda) (2.10) over random configurations within the limits; every
problem found is one line of :attr:`ArmReport.problems`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coop_pin.model import robots
from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError

LIMIT_KEYS = ("lower", "upper", "velocity", "effort")   # the attributes of a URDF <limit>
SAMPLES = 200              # configurations drawn for sigma_min(J) and cond(M^Lambda)
SAMPLE_RANGE = np.pi       # rad: |q| drawn within this where a limit is wider (a continuous joint's +-2 pi)
ZERO_MASS = 1e-9           # kg: a moving body lighter than this is reported
ZERO_INERTIA = 1e-12       # kg m^2: a moving body whose smallest principal moment is below this is reported


@dataclass(frozen=True)
class Spread:
    """Minimum, median and maximum of a sampled quantity."""

    min: float
    median: float
    max: float

    @classmethod
    def of(cls, x) -> Spread:
        return cls(float(np.min(x)), float(np.median(x)), float(np.max(x)))


@dataclass(frozen=True)
class ArmReport:
    """An arm from a URDF, as :func:`arm_report` found it.

    Attributes
    ----------
    arm : Arm                     the arm, base at the world origin
    joints : tuple of str         its joints, root to tip
    limits : ndarray, shape (n, 4)   lower, upper (rad or m), velocity (rad/s or m/s), effort (N m or N)
    missing : dict of str to tuple   per joint, the ``<limit>`` attributes the URDF leaves out
    masses : ndarray, shape (n,)  kg: the body each joint moves, locked bodies downstream folded in
    chain : tuple of str          base, the joints carrying the EE frame, the EE frame
    sigma_min : Spread            sigma_min(J) over the samples
    cond_task_inertia : Spread    cond(M^Lambda) over the samples where sigma_min(J) >= singular_tol
    samples : int                 configurations drawn (uniform within the limits)
    problems : tuple of str       one line per problem found
    """

    arm: Arm
    joints: tuple
    limits: np.ndarray
    missing: dict
    masses: np.ndarray
    chain: tuple
    sigma_min: Spread
    cond_task_inertia: Spread | None
    samples: int
    problems: tuple


def arm_report(urdf, joints, ee_frame: str, mount_frame: str | None = None, package_dirs=(),
               samples: int = SAMPLES, seed: int = 0) -> ArmReport:
    """Load the arm of ``urdf`` with ``joints`` and ``ee_frame`` and report on it (module docstring).

    An EE frame that is not downstream of the last joint (a scenario refuses it:
    :func:`coop_pin.model.robots.check_ee_downstream`) is one of the problems.

    Raises
    ------
    InputError
        What :meth:`Arm.from_urdf` refuses: a joint or frame not in the URDF, a mimic joint,
        joints that are not one serial chain, a mount frame downstream of a joint.
    """
    arm = Arm.from_urdf(urdf, joints, ee_frame, mount_frame=mount_frame, package_dirs=package_dirs,
                        name=Path(urdf).stem)
    try:
        robots.check_ee_downstream(arm.model, ee_frame, urdf)
        downstream = []
    except InputError as e:
        downstream = [f"ee_frame {ee_frame!r} is not {e.expected}"]
    model = arm.model
    limits = np.column_stack([arm.lower, arm.upper, arm.velocity_limit, arm.effort_limit])
    missing = _missing_limits(Path(urdf), tuple(joints))
    masses = np.array([model.inertias[j].mass for j in range(1, model.njoints)])
    sigma, cond = _sampled_conditioning(arm, samples, seed)
    regular = cond[np.isfinite(cond)]
    problems = downstream + _problems(arm, missing, int(np.sum(sigma >= arm.singular_tol)), regular.size)
    return ArmReport(arm, tuple(joints), limits, missing, masses, _chain(arm), Spread.of(sigma),
                     Spread.of(regular) if regular.size else None, samples, tuple(problems))


def _missing_limits(urdf: Path, joints: tuple) -> dict:
    """Per arm joint, the ``<limit>`` attributes its URDF element lacks (all four for a continuous
    joint without one)."""
    root = ET.fromstring(urdf.read_text())
    out = {}
    for joint in root.findall("joint"):
        if joint.get("name") in joints:
            limit = joint.find("limit")
            out[joint.get("name")] = tuple(k for k in LIMIT_KEYS if limit is None or limit.get(k) is None)
    return out


def _sampled_conditioning(arm: Arm, samples: int, seed: int):
    """sigma_min(J) and cond(M^Lambda) (inf where J or Lambda is singular) at ``samples`` random
    configurations, uniform within the limits (clipped to +-SAMPLE_RANGE)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(arm.lower, -SAMPLE_RANGE), np.minimum(arm.upper, SAMPLE_RANGE)
    sigma, cond = np.empty(samples), np.full(samples, np.inf)
    for k in range(samples):
        q = rng.uniform(lo, hi)
        sigma[k] = arm.sigma_min(q)
        if sigma[k] >= arm.singular_tol:
            try:
                cond[k] = np.linalg.cond(arm.task_inertia(q))
            except np.linalg.LinAlgError:      # Lambda singular: a chain of massless bodies
                pass
    return sigma, cond


def _chain(arm: Arm) -> tuple:
    """``("base", joints carrying the EE frame root to tip, ee_frame)``."""
    model, j, names = arm.model, arm.model.frames[arm.ee_id].parentJoint, []
    while j > 0:
        names.append(model.names[j])
        j = model.parents[j]
    return ("base", *reversed(names), arm.ee_frame)


def _problems(arm: Arm, missing: dict, regular_J: int, regular: int) -> list[str]:
    """One line per zero mass or inertia, missing limit, and a sample without a regular pose
    (``regular_J`` samples had sigma_min(J) >= singular_tol, ``regular`` of them a finite M^Lambda)."""
    model, lines = arm.model, []
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        if inertia.mass < ZERO_MASS:
            lines.append(f"joint {model.names[j]!r} moves a body of zero mass ({inertia.mass:g} kg)")
        elif np.linalg.eigvalsh(inertia.inertia).min() < ZERO_INERTIA:
            lines.append(f"joint {model.names[j]!r} moves a body with a zero principal moment of inertia "
                         f"({np.linalg.eigvalsh(inertia.inertia).min():g} kg m^2)")
    for name, keys in missing.items():
        if keys:
            lines.append(f"joint {name!r} has no {', '.join(keys)} limit in the URDF")
    if regular_J == 0:
        lines.append(f"sigma_min(J) < {arm.singular_tol:g} at every sample: no regular pose found")
    elif regular == 0:
        lines.append("Lambda(q) is singular at every regular sample: M^Lambda (2.10) does not exist")
    return lines
