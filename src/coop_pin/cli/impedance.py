"""``coop-pin impedance SCENARIO``: the apparent object impedance of Theorem 5 for a scenario."""

from __future__ import annotations

import numpy as np

from coop_pin.analysis import apparent_dynamics, commutation_residual, ultimate_bound
from coop_pin.dynamics.system import load_scenario


def register(sub) -> None:
    p = sub.add_parser("impedance", help="apparent object inertia, damping and stiffness (Theorem 5)")
    p.add_argument("scenario", help="path of a scenario TOML file (see robots/)")
    for name, default, unit in (("m", 10.0, "kg"), ("d", 180.0, "N s/m"), ("k", 300.0, "N/m"),
                                ("J", 0.5, "kg m^2, isotropic"), ("delta", 10.0, "N m s/rad"),
                                ("kappa", 50.0, "N m/rad")):
        p.add_argument(f"--{name}", type=float, default=default, help=f"every EE's {name}, {unit} (3.4.1: {default})")
    p.add_argument("--force", type=float, default=10.0, help="disturbance force bound for Theorem 7, N")
    p.add_argument("--torque", type=float, default=1.0, help="disturbance torque bound for Theorem 7, N m")
    p.set_defaults(handler=cmd_impedance)


def cmd_impedance(args) -> int:
    system = load_scenario(args.scenario)
    wMo, N = system.object_pose0, system.N
    R = wMo.rotation
    dyn = apparent_dynamics(system.grasp_vectors(wMo), [args.m] * N, np.tile(args.J * np.eye(3), (N, 1, 1)),
                            [args.d] * N, [args.delta] * N, [args.k] * N, [args.kappa] * N,
                            system.object.mass, R @ system.object.inertia @ R.T)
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
