"""``coop-pin check-arm URDF --joints J1 J2 ... --ee FRAME``: an arm from a URDF, checked before use.

Prints the joint count, each joint's limits (and the ones the URDF leaves out), the moving
bodies' masses, the EE frame's chain, sigma_min(J) and cond(M^Lambda) over random
configurations, and every problem found, one line each (:func:`coop_pin.model.arm_report.arm_report`).
Exit status 0 when no problem was found, 1 when some were, 2 when the arm cannot be loaded
(the one error line says why: a mimic joint, joints that are not one serial chain, a mount frame
downstream of a joint, ...).
"""

from __future__ import annotations

from coop_pin.model.arm_report import SAMPLES, arm_report


def register(sub) -> None:
    p = sub.add_parser("check-arm", help="check an arm from a URDF: limits, masses, chain, conditioning, problems")
    p.add_argument("urdf", help="the URDF file")
    p.add_argument("--joints", nargs="+", required=True, metavar="JOINT", help="the arm's joints, root to tip")
    p.add_argument("--ee", required=True, metavar="FRAME", help="the end-effector frame")
    p.add_argument("--mount", metavar="FRAME", help="the frame that becomes the arm's base (default the URDF root)")
    p.add_argument("--package-dir", action="append", default=[], metavar="DIR",
                   help="a folder holding the URDF's package:// meshes (repeatable; default: none, then "
                        "example-robot-data's)")
    p.add_argument("--samples", type=int, default=SAMPLES,
                   help=f"random configurations for sigma_min(J) and cond(M^Lambda) (default {SAMPLES})")
    p.set_defaults(handler=cmd_check_arm)


def cmd_check_arm(args) -> int:
    r = arm_report(args.urdf, args.joints, args.ee, args.mount, args.package_dir, samples=max(args.samples, 1))
    print(f"arm {r.arm.name!r} ({args.urdf}): {len(r.joints)} joints, moving mass {r.masses.sum():.4g} kg")
    columns = "".join(f"{c:>10s}" for c in ("lower", "upper", "velocity", "effort", "mass kg"))
    print(f"  {'joint':16s}{columns}  missing in URDF")
    for name, (lo, hi, vel, eff), m in zip(r.joints, r.limits, r.masses):
        missing = ", ".join(r.missing.get(name, ())) or "-"
        print(f"  {name:16s} {lo:9.4g} {hi:9.4g} {_limit(vel)} {_limit(eff)} {m:9.4g}  {missing}")
    print(f"  EE chain: {' -> '.join(r.chain)}")
    s = r.sigma_min
    print(f"  sigma_min(J) over {r.samples} samples: min {s.min:.3g}, median {s.median:.3g}, max {s.max:.3g}")
    if r.cond_task_inertia is not None:
        c = r.cond_task_inertia
        print(f"  cond(M^Lambda) where regular: min {c.min:.3g}, median {c.median:.3g}, max {c.max:.3g}")
    for line in r.problems:
        print(f"  problem: {line}")
    print(f"  {len(r.problems)} problem(s) found")
    return 1 if r.problems else 0


def _limit(x: float) -> str:
    """A velocity or effort limit, 9 wide; ``none`` for the unbounded ones of a continuous joint."""
    return f"{'none':>9s}" if x > 1e300 else f"{x:9.4g}"
