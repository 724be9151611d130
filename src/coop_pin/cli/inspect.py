"""``coop-pin robots``, ``coop-pin scenarios`` and ``coop-pin inspect SCENARIO``."""

from __future__ import annotations

import numpy as np

from coop_pin.dynamics.system import load_scenario
from coop_pin.model import robots
from coop_pin.model.scenario import describe_scenarios

SCENARIO_HELP = "a shipped scenario's name (see coop-pin scenarios) or the path of a scenario TOML file"


def register(sub) -> None:
    p = sub.add_parser("robots", help="list the registered arms")
    p.set_defaults(handler=cmd_robots)
    p = sub.add_parser("scenarios", help="list the shipped scenarios, one line each")
    p.set_defaults(handler=cmd_scenarios)
    p = sub.add_parser("inspect", help="closure, conditioning and grasp rank of a scenario")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.set_defaults(handler=cmd_inspect)


def cmd_robots(args) -> int:
    print(f"{'name':16s} {'dof':>3s}  {'ee_frame':24s} urdf (example-robot-data)")
    print(f"{'':16s} joint limits, root to tip: position [lower, upper] rad, velocity rad/s, effort N m")
    for name, nv, ee, urdf in robots.describe():
        limits = robots.joint_limits(name)
        print(f"{name:16s} {nv:3d}  {ee:24s} {urdf}")
        print(f"{'':16s} position {_ranges(limits.lower, limits.upper)}")
        print(f"{'':16s} velocity {_values(limits.velocity)}  effort {_values(limits.effort)}")
    return 0


def _ranges(lower, upper) -> str:
    return " ".join(f"[{lo:.2f}, {hi:.2f}]" for lo, hi in zip(lower, upper))


def _values(values) -> str:
    """Limits to 3 digits; a joint the URDF leaves unbounded (continuous: robots.UNBOUNDED) as 'none'."""
    return " ".join("none" if v >= robots.UNBOUNDED else f"{v:.3g}" for v in values)


def cmd_scenarios(args) -> int:
    for name, arms, mass, comment in describe_scenarios():
        print(f"{name:18s} {len(arms)} arms ({', '.join(arms)}), object {mass:g} kg: {comment}")
    return 0


def cmd_inspect(args) -> int:
    system = load_scenario(args.scenario)
    q = system.q0
    res = system.closure_residual(q, system.object_pose0)
    print(f"scenario {system.name!r} ({system.scenario_source}): {system.N} arms, object {system.object.mass:.6g} kg")
    if system.object.mesh is not None:
        mesh = system.object.mesh
        moments = ", ".join(f"{m:.4g}" for m in np.diag(system.object.inertia))
        print(f"  object mesh {mesh.path}: principal moments [{moments}] kg m^2 about the COM; mesh frame in the "
              f"object frame at {np.round(mesh.oMm.translation, 6).tolist()} m")
    for i, (arm, qi) in enumerate(zip(system.arms, q)):
        eig = np.linalg.eigvalsh(arm.task_inertia(qi))
        eig_s = ", ".join(f"{e:.3g}" for e in eig)
        print(f"  arm {i} {arm.name:13s} closure residual {res[i]:.2e}  sigma_min(J) {arm.sigma_min(qi):.3f}"
              f"  eig(M^Lambda) [{eig_s}]")
    G = system.grasp_matrix(q)
    print(f"  grasp matrix G: shape {G.shape}, rank {np.linalg.matrix_rank(G)}")
    print(f"  max closure residual {res.max():.2e} (m, rad; log6 norm)")
    return 0
