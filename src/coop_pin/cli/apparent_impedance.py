"""``coop-pin impedance SCENARIO``: the apparent object impedance of Theorem 5 for a scenario."""

from __future__ import annotations

import numpy as np

from coop_pin.analysis import apparent_dynamics, commutation_residual, ultimate_bound
from coop_pin.cli.common import finite
from coop_pin.cli.inspect import SCENARIO_HELP
from coop_pin.dynamics.system import load_scenario
from coop_pin.model.impedance_params import UNITS, ImpedanceParams, per_ee_arrays


def register(sub) -> None:
    p = sub.add_parser("impedance", help="apparent object inertia, damping and stiffness (Theorem 5)")
    p.add_argument("scenario", help=SCENARIO_HELP)
    thesis = ImpedanceParams()
    for name, default, unit in (("m", thesis.m, UNITS["m"]), ("d", thesis.d, UNITS["d"]), ("k", thesis.k, UNITS["k"]),
                                ("J", thesis.inertia[0, 0], UNITS["inertia"] + ", isotropic"),
                                ("delta", thesis.delta, UNITS["delta"]), ("kappa", thesis.kappa, UNITS["kappa"])):
        p.add_argument(f"--{name}", type=finite, default=default,
                       help=f"every EE's {name}, {unit} (default {default:g}, as in 3.4.1)")
    p.add_argument("--force", type=finite, default=10.0, help="disturbance force bound for Theorem 7, N (default 10)")
    p.add_argument("--torque", type=finite, default=1.0,
                   help="disturbance torque bound for Theorem 7, N m (default 1)")
    p.set_defaults(handler=cmd_impedance)


def cmd_impedance(args) -> int:
    params = ImpedanceParams(m=args.m, d=args.d, k=args.k, inertia=args.J * np.eye(3), delta=args.delta,
                             kappa=args.kappa)
    system = load_scenario(args.scenario)
    wMo, N = system.object_pose0, system.N
    R = wMo.rotation
    dyn = apparent_dynamics(system.grasp_vectors(wMo), **per_ee_arrays([params] * N), m_o=system.object.mass,
                            J_o=R @ system.object.inertia @ R.T)
    print(f"scenario {system.name!r}: {N} arms, object {system.object.mass} kg; world axes about the COM")
    with np.printoptions(precision=3, suppress=True, linewidth=120):
        for name, X in (("M (3.36)", dyn.M), ("D (3.37)", dyn.D), ("K (3.39)", dyn.K)):
            print(f"{name}:\n{X}")
    coupled = max(np.abs(X[:3, 3:]).max() / np.abs(X).max() for X in (dyn.M, dyn.D, dyn.K))
    print(f"translation-rotation coupling (largest off-diagonal block, relative): {coupled:.2e}")
    print(f"|D M^-1 K - K M^-1 D| / |D M^-1 K| = {commutation_residual(dyn):.2e}")
    ub = ultimate_bound(dyn, args.force, args.torque)
    print(f"decay rate {ub.decay_rate:.3f} 1/s; ultimate bound for |f| <= {args.force} N, |t| <= {args.torque} N m:"
          f" |dp| <= {ub.position * 1e3:.2f} mm, |dtheta| <= {ub.rotation * 1e3:.2f} mrad")
    return 0
