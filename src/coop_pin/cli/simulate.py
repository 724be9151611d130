"""``coop-pin simulate SCENARIO --task lift --duration 5 --out traj.npz``: the cooperative closed loop.

Every setting is checked, and the task is checked for reachability along its whole path,
before the simulation starts. A progress bar is drawn on a terminal only (stderr is a TTY),
so logs and CI stay quiet.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from coop_pin.control.coordination import ObjectCoordinator, squeeze_command
from coop_pin.control.task_run import CONTROLLERS, LoopSettings, run_task, summarize
from coop_pin.control.tasks import TASKS, check_reachable, make_task
from coop_pin.dynamics.system import load_scenario
from coop_pin.model.errors import InputError


def register(sub) -> None:
    p = sub.add_parser("simulate", help="run an object task in the cooperative closed loop (1 kHz)")
    p.add_argument("scenario", help="path of a scenario TOML file (see robots/)")
    p.add_argument("--task", default="lift", help=f"object task, one of {', '.join(sorted(TASKS))} (default lift)")
    p.add_argument("--duration", type=float, default=5.0, help="simulated time, s (default 5)")
    p.add_argument("--out", help="write the trajectory (.npz) here")
    p.add_argument("--rate", type=float, default=1000.0, help="control rate, Hz (default 1000)")
    p.add_argument("--controller", default="position_impedance", choices=CONTROLLERS)
    p.add_argument("--kp", type=float, default=1e3, help="joint PD gain K_P of (2.7), 1/s^2 (default 1e3)")
    p.add_argument("--squeeze", type=float, default=0.0,
                   help="internal force along EE 1 -> EE 2 (3.84), N; > 0 squeezes (default 0)")
    p.add_argument("--motion-time", type=float, default=None, help="override the task's motion duration T, s")
    p.add_argument("--record-every", type=int, default=10, help="record every n-th control instant (default 10)")
    p.set_defaults(handler=cmd_simulate)


def cmd_simulate(args) -> int:
    settings = LoopSettings(rate=args.rate, controller=args.controller, kp=args.kp)
    settings.check(args.duration)
    if args.record_every < 1:
        raise InputError("--record-every", args.record_every, "an integer >= 1")
    out = _check_out(args.out)
    system = load_scenario(args.scenario)
    task = make_task(args.task, system.object_pose0, T=args.motion_time)
    check_reachable(system, task)
    coordinator = ObjectCoordinator.from_system(system, task, z=squeeze_command(system.grasps, args.squeeze))
    progress = _ProgressBar() if sys.stderr.isatty() else None
    result = run_task(system, task, args.duration, settings, coordinator=coordinator, progress=progress,
                      reachability=False, record_every=args.record_every)
    s = summarize(system, result)
    print(f"scenario {system.name!r}, task {task.name!r} (T = {task.T:g} s), {args.duration:g} s at "
          f"{settings.rate:g} Hz, controller {settings.controller} (K_P = {settings.kp:g})")
    print(f"  object position error   peak {s.position_error_peak:.3e} m    final {s.position_error_final:.3e} m")
    print(f"  object orientation error peak {s.orientation_error_peak:.3e} rad  "
          f"final {s.orientation_error_final:.3e} rad")
    print(f"  peak internal wrench (Ker G part) {s.internal_force_peak:.3e} N, {s.internal_torque_peak:.3e} N m")
    print(f"  max grasp constraint residual {s.residual_peak:.3e} (m, rad)")
    print(f"  wall time {s.wall_time:.2f} s, real-time factor {s.realtime_factor:.2f}")
    if out is not None:
        traj = result.trajectory
        traj.meta.update(scenario=str(args.scenario), task=task.name, task_T=task.T, squeeze=args.squeeze,
                         controller=settings.controller, kp=settings.kp, summary=s.__dict__)
        traj.save(out)
        print(f"  trajectory written to {out}")
    return 0


def _check_out(out):
    if out is None:
        return None
    folder = Path(out).resolve().parent
    if not (folder.is_dir() and os.access(folder, os.W_OK)):
        raise InputError("--out", out, f"a file in an existing, writable folder ({folder} is not)")
    return Path(out)


class _ProgressBar:
    """A one-line progress bar on stderr."""

    def __call__(self, k: int, steps: int) -> None:
        frac = k / max(steps, 1)
        bar = "#" * int(40 * frac)
        sys.stderr.write(f"\r  [{bar:<40s}] {100 * frac:5.1f} %")
        if k >= steps:
            sys.stderr.write("\n")
        sys.stderr.flush()
