"""``coop-pin bounds ROBOT``: Lemma 3's suprema and the gain of a robust design from a resumable sweep.

Every option is checked before any work. The sweep runs as a ``lemma3`` campaign
(:mod:`coop_pin.experiments.campaigns.lemma3_chunks`) into the Zarr store ``--out``: on a local
cluster of one worker process per core by default (``--workers N``: N processes, ``--workers 0``:
in this process), or on the Dask scheduler ``--scheduler tcp://HOST:PORT``; it prints the samples
per second it computed. An interrupted sweep keeps its finished chunks and the same command resumes it.
"""

from __future__ import annotations

import os

import numpy as np

from coop_pin.cli.common import finite, output_folder
from coop_pin.experiments.campaigns import lemma3_spec, run_campaign, sweep_store_bounds
from coop_pin.experiments.campaigns.lemma3_chunks import ESTIMATES
from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError
from coop_pin.robust.controllers import DESIGNS
from coop_pin.robust.gains import design_gains, sliding_gains
from coop_pin.robust.sweep import UncertainSet, sweep_bounds
from coop_pin.robust.uncertain_models import DiagonalEstimate, nominal_estimate, payload_estimate


def _numbers(option: str, text: str, sep: str, counts: tuple, expected: str) -> list[float]:
    """``text`` split at ``sep`` into ``counts`` floats, or InputError naming ``option``."""
    try:
        parts = [float(p) for p in text.split(sep)]
    except ValueError:
        parts = []
    if len(parts) not in counts or not np.all(np.isfinite(parts)):
        raise InputError(option, text, expected)
    return parts


def _range(text: str) -> tuple[float, float]:
    parts = _numbers("--payload", text, ":", (1, 2), "LOW:HIGH in kg (e.g. 0:3) or one value")
    return (parts[0], parts[-1])


def _com(text: str) -> tuple[float, float, float]:
    return tuple(_numbers("--payload-com", text, ",", (3,), "x,y,z in m (EE frame)"))


def register(sub) -> None:
    p = sub.add_parser("bounds", help="Lemma 3: sup alpha (3.75), Phi (3.76), ||Lambda^-1||, sliding gains")
    p.add_argument("robot", help="registered arm (coop-pin robots)")
    p.add_argument("--payload", default="0:3", help="payload mass range LOW:HIGH, kg (default 0:3)")
    p.add_argument("--payload-com", default="0,0,0.05", help="payload COM in the EE frame, m (default 0,0,0.05)")
    p.add_argument("--link-error", type=finite, default=0.1,
                   help="relative link mass/inertia error, a fraction (default 0.1)")
    p.add_argument("--samples", type=finite, default=1e5, help="Sobol samples of (q, v, payload) (default 1e5)")
    p.add_argument("--estimate", choices=ESTIMATES, default="nominal", help="Lambda_hat design (default nominal)")
    p.add_argument("--seed", type=int, default=0, help="seed of link errors and Sobol scrambling (default 0)")
    p.add_argument("--chunk", type=int, default=2**16, help="samples per chunk file, >= 1 (default 65536)")
    p.add_argument("--qdd-max", type=finite, default=5.0, help="Q_M >= sup ||xi_dd^d|| of (3.74), rad/s^2 (default 5)")
    p.add_argument("--kp", type=finite, default=100.0, help="K_P = kp I, 1/s^2 (default 100)")
    p.add_argument("--kd", type=finite, default=20.0, help="K_D = kd I, 1/s (default 20)")
    p.add_argument("--e-max", type=finite, default=0.1,
                   help="bound of ||(xi_tilde, xi_tilde_dot)|| for rho, rad and rad/s (default 0.1)")
    p.add_argument("--design", choices=DESIGNS, default="book",
                   help="robust term whose gain is printed: book (3.72), weighted, torque (docs/lemma3.md); "
                        "default book")
    p.add_argument("--out", required=True,
                   help="Zarr store of the sweep's chunks and summary.json: a new or empty folder, or a sweep's "
                        "store to resume")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: one per core; 0: in this process)")
    p.add_argument("--scheduler", help="run on the Dask scheduler at tcp://HOST:PORT instead")
    p.set_defaults(handler=cmd_bounds, saved=_saved)


def _saved(args) -> str:
    return f"the finished chunks of the sweep are saved in {args.out}: run the same command again to resume"


def _estimate(args, arm: Arm, uset: UncertainSet):
    if args.estimate == "nominal":
        return nominal_estimate(arm)
    if args.estimate == "payload":
        return payload_estimate(arm, uset.payload_range, uset.payload_com)
    pilot = sweep_bounds(uset, nominal_estimate(arm), 4096, seed=args.seed + 1)
    print(f"diagonal design from a 4096-sample pilot: B_m = {pilot.B_m:.4g}, B_M = {pilot.B_M.refined:.4g}")
    return DiagonalEstimate.from_bounds(pilot.B_m, pilot.B_M.refined, gamma_arm=arm)


def cmd_bounds(args) -> int:
    n = int(args.samples)
    if n < 1:
        raise InputError("--samples", args.samples, "a number of samples >= 1")
    if args.chunk < 1:
        raise InputError("--chunk", args.chunk, "a number of samples per chunk >= 1")
    output_folder("--out", args.out, create=True)
    arm = Arm.from_robot(args.robot)
    uset = UncertainSet(arm, _range(args.payload), _com(args.payload_com), args.link_error, seed=args.seed)
    est = _estimate(args, arm, uset)
    spec = lemma3_spec(args.robot, uset.payload_range, uset.payload_com, args.link_error, n, seed=args.seed,
                       chunk=args.chunk, estimate=args.estimate, estimate_c=getattr(est, "c", 0.0))
    run = run_campaign(spec, args.out, workers=args.workers, scheduler=args.scheduler)
    _print_rate(args, n, run)
    b = sweep_store_bounds(args.out)
    print(f"{args.robot}: payload {uset.payload_range} kg, link error {args.link_error:g}, estimate {est.name}, "
          f"{b.n_samples} Sobol samples + local refinement")
    print(f"  {'quantity':28s} {'sampled':>12s} {'refined':>12s} {'moved':>8s}")
    for label, s in (("alpha (3.75)", b.alpha), ("Phi (3.76), N m", b.phi), ("B_M = sup||Lambda^-1||", b.B_M),
                     ("sup||Lambda||, kg m^2", b.inertia_max), ("sup||Lambda^-1 dGamma||", b.inv_phi),
                     ("alpha, Lambda-weighted norm", b.alpha_radius)):
        print(f"  {label:28s} {s.sampled:12.5g} {s.refined:12.5g} {100 * s.moved:7.2f}%")
    print(f"  B_m = 1/sup||Lambda|| = {b.B_m:.5g};  (3.75) fails (alpha >= 1) at {b.failures.count} samples "
          f"({100 * b.failures.fraction:.2f}%)")
    g = sliding_gains(b, args.qdd_max, args.kp * np.eye(arm.nv), args.kd * np.eye(arm.nv), args.e_max)
    print(f"  rho book = {g.book:.5g} rad/s^2 (Q_M {args.qdd_max:g}, ||K|| {g.K_norm:.4g}, e_max {args.e_max:g});"
          f"  rho (3.79) = Phi = {g.thesis:.5g}")
    if args.design != "book":
        _print_design(args, arm, b)
    print(f"  results in {args.out}/summary.json")
    return 0


def _print_rate(args, n: int, run) -> None:
    """Samples per second of the chunks this call computed (none on a finished sweep's rerun)."""
    computed = sum(min(args.chunk, n - i * args.chunk) for i in run.computed)
    if computed:
        where = (f"scheduler {args.scheduler}" if args.scheduler else "this process" if args.workers == 0
                 else f"{args.workers or os.cpu_count()} local worker processes")
        print(f"sweep: {computed} samples in {run.seconds:.3g} s wall, {computed / run.seconds:.4g} samples/s "
              f"({where})")


def _print_design(args, arm: Arm, b) -> None:
    """The weighted or torque-level gain, with the suprema it uses and against the torque limits."""
    n = arm.nv
    g = design_gains(b, args.qdd_max, args.kp * np.eye(n), args.kd * np.eye(n), args.e_max)
    lim = float(np.min(arm.effort_limit))
    if args.design == "torque":
        print(f"  torque-level rho' = sqrt(cond) (Delta r + Phi) = {g.torque:.5g} N m  (cond {b.cond.refined:.4g}, "
              f"Delta = ||Lambda_hat - Lambda|| {b.inertia_error.refined:.4g} kg m^2, r {g.r:.4g} rad/s^2, "
              f"Phi {b.phi.refined:.4g} N m);  {g.torque / lim:.3g} x the smallest torque limit ({lim:g} N m)")
    else:
        print(f"  weighted rho_W = {g.weighted:.5g} (alpha_L {b.alpha_radius.refined:.4g}, needs < 1), robust torque "
              f"<= {g.weighted_torque:.5g} N m = {g.weighted_torque / lim:.3g} x the smallest torque limit "
              f"({lim:g} N m)")
