"""``coop-pin simulate SCENARIO --task lift --duration 5 --out traj.npz``: the cooperative closed loop.

``--grasp-bias ROT DISP`` gives the coordinator each follower's grasp biased by ROT rad and
DISP m (:func:`coop_pin.experiments.adaptive_cooperation.follower_bias`) with setpoints built
from the estimates; ``--adapt`` estimates the grasps online and feeds them back
(:func:`~coop_pin.experiments.adaptive_cooperation.run_adaptive`). Tasks: those of
:data:`coop_pin.control.tasks.TASKS` and the oscillations ``wobble`` (two axes, exciting) and
``swing`` (one axis) of :data:`coop_pin.control.tasks.OSCILLATIONS`.

Every setting is checked, and the task is checked for reachability along its whole path,
before the simulation starts. A progress bar is drawn on a terminal only (stderr is a TTY),
so logs and CI stay quiet.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from coop_pin.control.coordination import ObjectCoordinator
from coop_pin.control.task_run import CONTROLLERS, LoopSettings, run_task, summarize
from coop_pin.control.tasks import OSCILLATIONS, TASKS, check_reachable, make_oscillation, make_task
from coop_pin.dynamics.system import load_scenario
from coop_pin.experiments.adaptive_cooperation import follower_bias, run_adaptive
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError

TASK_NAMES = sorted({*TASKS, *OSCILLATIONS})


def register(sub) -> None:
    p = sub.add_parser("simulate", help="run an object task in the cooperative closed loop (1 kHz)")
    p.add_argument("scenario", help="path of a scenario TOML file (see robots/)")
    p.add_argument("--task", default="lift", help=f"object task, one of {', '.join(TASK_NAMES)} (default lift)")
    p.add_argument("--duration", type=float, default=5.0, help="simulated time, s (default 5)")
    p.add_argument("--out", help="write the trajectory (.npz) here")
    p.add_argument("--rate", type=float, default=1000.0, help="control rate, Hz (default 1000)")
    p.add_argument("--controller", default="position_impedance", choices=CONTROLLERS)
    p.add_argument("--kp", type=float, default=1e3, help="joint PD gain K_P of (2.7), 1/s^2 (default 1e3)")
    p.add_argument("--squeeze", type=float, default=0.0,
                   help="internal force along EE 1 -> EE 2 (3.84), N; > 0 squeezes (default 0)")
    p.add_argument("--motion-time", type=float, default=None, help="override the task's motion duration T, s")
    p.add_argument("--record-every", type=int, default=10, help="record every n-th control instant (default 10)")
    p.add_argument("--grasp-bias", type=float, nargs=2, metavar=("ROT", "DISP"), default=None,
                   help="bias every follower's grasp in the coordinator by ROT rad and DISP m")
    p.add_argument("--adapt", action="store_true", help="estimate the grasps online and feed them back")
    p.set_defaults(handler=cmd_simulate)


def cmd_simulate(args) -> int:
    settings = LoopSettings(rate=args.rate, controller=args.controller, kp=args.kp)
    settings.check(args.duration)
    if args.record_every < 1:
        raise InputError("--record-every", args.record_every, "an integer >= 1")
    estimates = args.adapt or args.grasp_bias is not None
    if estimates and args.squeeze != 0.0:
        raise InputError("--squeeze", args.squeeze, "0 together with --grasp-bias or --adapt")
    out = _check_out(args.out)
    system = load_scenario(args.scenario)
    task = _task(system, args)
    check_reachable(system, task)
    progress = _ProgressBar() if sys.stderr.isatty() else None
    if estimates:
        bias = follower_bias(system.N - 1, *(args.grasp_bias or (0.0, 0.0)))
        run = run_adaptive(system, task, args.duration, *bias, adapt=args.adapt, settings=settings,
                           record_every=args.record_every, progress=progress)
        result = run.loop
    else:
        coordinator = ObjectCoordinator.from_system(system, task, z=_squeeze(system, args.squeeze))
        result = run_task(system, task, args.duration, settings, coordinator=coordinator, progress=progress,
                          reachability=False, record_every=args.record_every)
    s = _print_summary(system, task, settings, args, result)
    if estimates:
        _print_estimates(run, args)
    if out is not None:
        traj = result.trajectory
        traj.meta.update(scenario=str(args.scenario), task=task.name, task_T=task.T, squeeze=args.squeeze,
                         controller=settings.controller, kp=settings.kp, summary=s.__dict__,
                         grasp_bias=args.grasp_bias, adapt=bool(args.adapt))
        traj.save(out)
        print(f"  trajectory written to {out}")
    return 0


def _task(system, args):
    """The named object task (oscillations run for the whole ``--duration``)."""
    check.one_of("--task", args.task, TASK_NAMES)
    if args.task in OSCILLATIONS:
        return make_oscillation(args.task, system.object_pose0, args.duration)
    return make_task(args.task, system.object_pose0, T=args.motion_time)


def _print_summary(system, task, settings, args, result):
    s = summarize(system, result)
    print(f"scenario {system.name!r}, task {task.name!r} (T = {task.T:g} s), {args.duration:g} s at "
          f"{settings.rate:g} Hz, controller {settings.controller} (K_P = {settings.kp:g})")
    print(f"  object position error   peak {s.position_error_peak:.3e} m    final {s.position_error_final:.3e} m")
    print(f"  object orientation error peak {s.orientation_error_peak:.3e} rad  "
          f"final {s.orientation_error_final:.3e} rad")
    print(f"  peak internal wrench (Ker G part) {s.internal_force_peak:.3e} N, {s.internal_torque_peak:.3e} N m")
    print(f"  max grasp constraint residual {s.residual_peak:.3e} (m, rad)")
    print(f"  wall time {s.wall_time:.2f} s, real-time factor {s.realtime_factor:.2f}")
    return s


def _print_estimates(run, args):
    rot, disp = run.rotation_error[-1].max(), run.displacement_error[-1].max()
    mode = "adapted online" if args.adapt else "fixed (estimator as monitor only)"
    print(f"  grasp estimates {mode}: final errors {rot:.3e} rad, {disp:.3e} m; "
          f"PE monitor let {100 * run.excited.mean():.1f} % of the recorded instants update")
    print(f"  final internal wrench (Ker G part) {run.internal_force[-1]:.3e} N, {run.internal_torque[-1]:.3e} N m")


def _check_out(out):
    if out is None:
        return None
    folder = Path(out).resolve().parent
    if not (folder.is_dir() and os.access(folder, os.W_OK)):
        raise InputError("--out", out, f"a file in an existing, writable folder ({folder} is not)")
    return Path(out)


def _squeeze(system, force: float):
    """z of (3.84) in object axes: ``force`` along the unit vector from grasp 1 to grasp 2."""
    if force == 0.0:
        return None
    e = system.grasps[1].translation - system.grasps[0].translation
    z = np.zeros(6 * (system.N - 1))
    z[:3] = force * e / np.linalg.norm(e)
    return z


class _ProgressBar:
    """A one-line progress bar on stderr."""

    def __call__(self, k: int, steps: int) -> None:
        frac = k / max(steps, 1)
        bar = "#" * int(40 * frac)
        sys.stderr.write(f"\r  [{bar:<40s}] {100 * frac:5.1f} %")
        if k >= steps:
            sys.stderr.write("\n")
        sys.stderr.flush()
