"""``coop-pin bounds ROBOT`` or ``coop-pin bounds --scenario FILE --arm I``: Lemma 3's suprema and the
gain of a robust design from a resumable sweep.

The arm is a registered one (at the origin, gravity -z) or arm I of a scenario file as the
scenario mounts it (any arm a scenario takes: a URDF of your own too); the campaign records the
SHA-256 of the scenario, its URDFs and its mesh. Every option is checked before any work, an
arm without finite velocity limits (the sweep draws joint velocities within them) included.
The sweep runs as a ``lemma3`` campaign
(:mod:`coop_pin.experiments.campaigns.lemma3_chunks`) into the Zarr store ``--out``: on a local
cluster of one worker process per core by default (``--workers N``: N processes, ``--workers 0``:
in this process), or on the Dask scheduler ``--scheduler tcp://HOST:PORT``; it prints the samples
per second it computed. An interrupted sweep keeps its finished chunks and the same command resumes it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from coop_pin.cli.common import finite, output_folder
from coop_pin.experiments.campaigns import lemma3_spec, run_campaign, sweep_store_bounds
from coop_pin.experiments.campaigns.lemma3_chunks import ESTIMATES, sweep_arm, sweep_arm_key
from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError
from coop_pin.robust.controllers import DESIGNS
from coop_pin.robust.gains import design_gains, sliding_gains
from coop_pin.robust.sweep import HOPS, PILOT_SAMPLES, TOP_K, LemmaBounds, UncertainSet, diagonal_design
from coop_pin.robust.uncertain_models import nominal_estimate, payload_estimate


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
    p.add_argument("robot", nargs="?", help="registered arm (coop-pin robots); or give --scenario")
    p.add_argument("--scenario", help="instead of ROBOT: a scenario file (or shipped name) whose arm --arm is swept")
    p.add_argument("--arm", type=int, default=None, help="with --scenario: the arm's index, from 0 (default 0)")
    p.add_argument("--payload", default="0:3", help="payload mass range LOW:HIGH, kg (default 0:3)")
    p.add_argument("--payload-com", default="0,0,0.05", help="payload COM in the EE frame, m (default 0,0,0.05)")
    p.add_argument("--link-error", type=finite, default=0.1,
                   help="relative link mass/inertia error, a fraction (default 0.1)")
    p.add_argument("--samples", type=finite, default=1e5, help="Sobol samples of (q, v, payload) (default 1e5)")
    p.add_argument("--estimate", choices=ESTIMATES, default="nominal", help="Lambda_hat design (default nominal)")
    p.add_argument("--seed", type=int, default=0, help="seed of the link errors and the Sobol scrambling (default 0)")
    p.add_argument("--sobol-seed", type=int,
                   help="seed of the Sobol scrambling alone (default: --seed): the same uncertainty set, other samples")
    p.add_argument("--chunk", type=int, default=2**16, help="samples per chunk file, >= 1 (default 65536)")
    p.add_argument("--starts", type=int, default=TOP_K,
                   help=f"worst samples kept per quantity, the refinement's starts, >= 1 (default {TOP_K})")
    p.add_argument("--hops", type=int, default=HOPS,
                   help=f"reflection hops leave the local maxima of a quantity, highest first, until this many "
                        f"in a row climbed no higher, >= 0 (default {HOPS})")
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
    est, pilot = diagonal_design(uset, seed=args.seed + 1)
    print(f"diagonal design from a {PILOT_SAMPLES}-sample pilot: "
          f"B_m = {_bound(pilot.inertia_max, pilot.B_m, '.4g', '<=')}, "
          f"B_M = {_bound(pilot.B_M, pilot.B_M.refined, '.4g')}")
    return est


def cmd_bounds(args) -> int:
    n = int(args.samples)
    if n < 1:
        raise InputError("--samples", args.samples, "a number of samples >= 1")
    if args.chunk < 1:
        raise InputError("--chunk", args.chunk, "a number of samples per chunk >= 1")
    if args.starts < 1 or args.hops < 0:
        bad = ("--starts", args.starts, ">= 1") if args.starts < 1 else ("--hops", args.hops, ">= 0")
        raise InputError(bad[0], bad[1], f"a number of {bad[0][2:]} {bad[2]}")
    output_folder("--out", args.out, create=True)
    key, label = _arm(args)
    arm = sweep_arm(key)
    uset = UncertainSet(arm, _range(args.payload), _com(args.payload_com), args.link_error, seed=args.seed)
    est = _estimate(args, arm, uset)
    sobol_seed = args.seed if args.sobol_seed is None else args.sobol_seed
    spec = lemma3_spec(args.robot, uset.payload_range, uset.payload_com, args.link_error, n, seed=sobol_seed,
                       chunk=args.chunk, estimate=args.estimate, estimate_c=getattr(est, "c", 0.0),
                       link_seed=args.seed, top_k=args.starts, scenario=args.scenario, arm=args.arm or 0)
    run = run_campaign(spec, args.out, workers=args.workers, scheduler=args.scheduler)
    _print_rate(args, n, run)
    b = sweep_store_bounds(args.out, hops=args.hops)
    print(f"{label}: payload {uset.payload_range} kg, link error {args.link_error:g}, estimate {est.name}, "
          f"{b.n_samples} Sobol samples + local refinement")
    _print_suprema(b)
    print(f"  B_m = 1/sup||Lambda|| = {_bound(b.inertia_max, b.B_m, '.5g', '<=')};  (3.75) fails (alpha >= 1) at "
          f"{b.failures.count} samples ({100 * b.failures.fraction:.2f}%)")
    g = sliding_gains(b, args.qdd_max, args.kp * np.eye(arm.nv), args.kd * np.eye(arm.nv), args.e_max)
    book = _bound((b.alpha, b.phi, b.B_M), g.book, '.5g')
    print(f"  rho book = {book} rad/s^2 (Q_M {args.qdd_max:g}, ||K|| {g.K_norm:.4g}, e_max {args.e_max:g});"
          f"  rho (3.79) = Phi = {_bound(b.phi, g.thesis, '.5g')}")
    if args.design != "book":
        _print_design(args, arm, b)
    print(f"  results in {args.out}/summary.json")
    return 0


def _arm(args) -> tuple[tuple, str]:
    """The swept arm's key (:func:`~coop_pin.experiments.campaigns.lemma3_chunks.sweep_arm`) and label:
    ROBOT, or --scenario's arm --arm (its file resolved as the campaign spec resolves it)."""
    if (args.robot is None) == (args.scenario is None):
        raise InputError("ROBOT", args.robot, "a registered arm (coop-pin robots), or --scenario FILE --arm I instead")
    if args.robot is not None:
        if args.arm is not None:
            raise InputError("--arm", args.arm, "no --arm without --scenario")
        return ("robot", args.robot), args.robot
    settings = lemma3_spec(None, (0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 1, scenario=args.scenario,   # the arm's part only
                           arm=args.arm or 0).settings
    return sweep_arm_key(settings), f"arm {settings['arm']} of {Path(settings['scenario']).name}"


def _print_rate(args, n: int, run) -> None:
    """Samples per second of the chunks this call computed (none on a finished sweep's rerun)."""
    computed = sum(min(args.chunk, n - i * args.chunk) for i in run.computed)
    if computed:
        where = (f"scheduler {args.scheduler}" if args.scheduler else "this process" if args.workers == 0
                 else f"{args.workers or os.cpu_count()} local worker processes")
        print(f"sweep: {computed} samples in {run.seconds:.3g} s wall, {computed / run.seconds:.4g} samples/s "
              f"({where})")


SUPREMA = (("alpha (3.75)", "alpha"), ("Phi (3.76), N m", "phi"), ("B_M = sup||Lambda^-1||", "B_M"),
           ("sup||Lambda||, kg m^2", "inertia_max"), ("sup||Lambda^-1 dGamma||", "inv_phi"),
           ("alpha, Lambda-weighted norm", "alpha_radius"))


def _print_suprema(b: LemmaBounds) -> None:
    """The sampled and refined suprema, whether each refinement converged, its last step and how
    many of its starts reached it; a value that did not converge is printed as a lower bound."""
    print(f"  {'quantity':28s} {'sampled':>12s} {'refined':>13s} {'moved':>8s} {'converged':>9s} {'last step':>9s} "
          f"{'agree/starts':>12s}")
    for label, name in SUPREMA:
        s = getattr(b, name)
        print(f"  {label:28s} {s.sampled:12.5g} {_bound(s, s.refined, '.5g'):>13s} {100 * s.moved:7.2f}% "
              f"{'yes' if s.converged else 'NO':>9s} {s.last_step:9.1e} {f'{s.agreeing}/{s.starts}':>12s}")
    if b.not_converged():
        print(f"  not converged (printed as '>= lower bound', not a supremum): {', '.join(b.not_converged())}")


def _bound(sups, value: float, fmt: str, sign: str = ">=") -> str:
    """``value`` formatted, prefixed by ``sign`` where a supremum of ``sups`` (one or a tuple) it comes
    from did not converge: a sampled value then only bounds the true one (``>=`` for a supremum and
    the gains that grow with it, ``<=`` for B_m = 1 / sup ||Lambda||)."""
    sups = sups if isinstance(sups, tuple) else (sups,)
    text = format(value, fmt)
    return text if all(s.converged for s in sups) else f"{sign} {text}"


def _print_design(args, arm: Arm, b) -> None:
    """The weighted or torque-level gain, with the suprema it uses and against the torque limits."""
    n = arm.nv
    g = design_gains(b, args.qdd_max, args.kp * np.eye(n), args.kd * np.eye(n), args.e_max)
    lim = float(np.min(arm.effort_limit))
    if args.design == "torque":
        used = (b.cond, b.inertia_error, b.phi)
        print(f"  torque-level rho' = sqrt(cond) (Delta r + Phi) = {_bound(used, g.torque, '.5g')} N m  "
              f"(cond {_bound(b.cond, b.cond.refined, '.4g')}, Delta = ||Lambda_hat - Lambda|| "
              f"{_bound(b.inertia_error, b.inertia_error.refined, '.4g')} kg m^2, r {g.r:.4g} rad/s^2, "
              f"Phi {_bound(b.phi, b.phi.refined, '.4g')} N m);  {_bound(used, g.torque / lim, '.3g')} x the smallest "
              f"torque limit ({lim:g} N m)")
    else:
        used = (b.alpha_radius, b.estimate_norm, b.inv_phi_weighted)
        print(f"  weighted rho_W = {_bound(used, g.weighted, '.5g')} (alpha_L "
              f"{_bound(b.alpha_radius, b.alpha_radius.refined, '.4g')}, needs < 1), robust torque "
              f"<= {_bound(used, g.weighted_torque, '.5g')} N m = {_bound(used, g.weighted_torque / lim, '.3g')} x "
              f"the smallest torque limit ({lim:g} N m)")
