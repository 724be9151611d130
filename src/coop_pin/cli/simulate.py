"""``coop-pin simulate SCENARIO --task lift --duration 5 --out traj.npz``: the cooperative closed loop.

``--grasp-bias ROT DISP`` gives the coordinator each follower's grasp biased by ROT rad and
DISP m (:func:`coop_pin.experiments.adaptive_cooperation.follower_bias`) with setpoints built
from the estimates; ``--adapt`` estimates the grasps online and feeds them back
(:func:`~coop_pin.experiments.adaptive_cooperation.run_adaptive`); both start with its blend
(setpoints ramped from the measured EE poses over ``START_BLEND`` = 1 s, the estimator started
when the ramp ends). Tasks: those of
:data:`coop_pin.control.tasks.TASKS` and the oscillations ``wobble`` (two axes, exciting) and
``swing`` (one axis) of :data:`coop_pin.control.tasks.OSCILLATIONS`.

Every setting is checked, and the task is checked for reachability along its whole path,
before the simulation starts. A progress bar is drawn on a terminal only (stderr is a TTY),
so logs and CI stay quiet.
"""

from __future__ import annotations

from coop_pin.cli.common import finite, missing_extra, output_file, print_header, print_summary, task_name
from coop_pin.cli.inspect import SCENARIO_HELP
from coop_pin.control.coordination import ObjectCoordinator, squeeze_command
from coop_pin.control.task_run import CONTROLLERS, LoopSettings, run_task, summarize
from coop_pin.control.tasks import OSCILLATIONS, TASKS, check_reachable, make_oscillation, make_task
from coop_pin.dynamics.system import load_scenario
from coop_pin.experiments.adaptive_cooperation import follower_bias, run_adaptive
from coop_pin.model.errors import InputError
from coop_pin.optimal import require_crocoddyl

TASK_NAMES = sorted({*TASKS, *OSCILLATIONS})


def register(sub) -> None:
    p = sub.add_parser("simulate", help="run an object task in the cooperative closed loop")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("--task", help=f"object task, one of {', '.join(TASK_NAMES)} (default: the scenario's task key, "
                                  "else lift)")
    p.add_argument("--duration", type=finite, default=5.0, help="simulated time, s (default 5)")
    p.add_argument("--out", help="write the trajectory (.npz) to this file, in an existing folder (default: none)")
    p.add_argument("--rate", type=finite, default=1000.0, help="control rate, Hz (default 1000)")
    p.add_argument("--controller", default="position_impedance", choices=CONTROLLERS,
                   help="position_impedance: (2.13) through the joint PD (2.7); task_tracking: (2.23) "
                        "(default position_impedance)")
    p.add_argument("--kp", type=finite, default=1e3, help="joint PD gain K_P of (2.7), 1/s^2 (default 1e3)")
    p.add_argument("--squeeze", type=finite, default=0.0,
                   help="internal force along EE 1 -> EE 2 (3.84), N; > 0 squeezes (default 0)")
    p.add_argument("--motion-time", type=finite, default=None,
                   help="the task's motion duration T, s (default: the task's own, 3 s for lift)")
    p.add_argument("--record-every", type=int, default=10, help="record every n-th control instant (default 10)")
    p.add_argument("--grasp-bias", type=finite, nargs=2, metavar=("ROT", "DISP"), default=None,
                   help="bias every follower's grasp in the coordinator by ROT rad and DISP m (default: none)")
    p.add_argument("--adapt", action="store_true",
                   help="estimate the grasps online and feed them back to the coordinator (default off)")
    p.add_argument("--plan", metavar="PLAN.npz", default=None,
                   help="track a plan (coop-pin optimize) instead of --task: its torques as feed-forward plus "
                        "the impedance feedback (2.22) about its motion (default: none)")
    p.set_defaults(handler=cmd_simulate)


def cmd_simulate(args) -> int:
    settings = LoopSettings(rate=args.rate, controller=args.controller, kp=args.kp)
    settings.check(args.duration)
    if args.record_every < 1:
        raise InputError("--record-every", args.record_every, "an integer >= 1")
    estimates = args.adapt or args.grasp_bias is not None
    if estimates and args.squeeze != 0.0:
        raise InputError("--squeeze", args.squeeze, "0 together with --grasp-bias or --adapt")
    out = output_file("--out", args.out)
    if args.plan is not None and (status := missing_extra("simulate", require_crocoddyl)) is not None:
        return status
    system = load_scenario(args.scenario)
    if args.plan is not None:
        return _simulate_plan(system, args, settings, out)
    task = _task(system, args)
    check_reachable(system, task)
    print_header(system, task, settings, args.duration)
    if estimates:
        bias = follower_bias(system.N - 1, *(args.grasp_bias or (0.0, 0.0)))
        run = run_adaptive(system, task, args.duration, *bias, adapt=args.adapt, settings=settings,
                           record_every=args.record_every)
        result = run.loop
    else:
        coordinator = ObjectCoordinator.from_system(system, task, z=squeeze_command(system.grasps, args.squeeze))
        result = run_task(system, task, args.duration, settings, coordinator=coordinator, reachability=False,
                          record_every=args.record_every)
    s = summarize(system, result)
    print_summary(s)
    if estimates:
        _print_estimates(run, args)
    if out is not None:
        traj = result.trajectory
        traj.meta.update(task=task.name, task_T=task.T, squeeze=args.squeeze, controller=settings.controller,
                         kp=settings.kp, summary=s.__dict__, grasp_bias=args.grasp_bias, adapt=bool(args.adapt))
        traj.save(out)
        print(f"  trajectory written to {out}")
    return 0


def _simulate_plan(system, args, settings, out) -> int:
    """``--plan``: the plan in the closed loop (:func:`coop_pin.optimal.execution.run_plan`) on the exact plant."""
    from coop_pin.optimal.execution import run_plan  # crocoddyl loads only for a plan
    from coop_pin.optimal.plan_file import check_plan_system, load_plan

    if estimates_or_squeeze(args):
        raise InputError("--plan", args.plan, "a plan without --grasp-bias, --adapt or --squeeze")
    plan = load_plan(args.plan)
    check_plan_system(plan, system, args.scenario)
    print(f"scenario {system.name!r}, plan {args.plan} ({plan.t[-1]:g} s, {plan.meta.get('task')}, "
          f"{'converged' if plan.report.converged else 'NOT converged'}), {args.duration:g} s at {settings.rate:g} Hz, "
          f"plan torques + impedance feedback", flush=True)
    result = run_plan(system, plan, args.duration, rate=settings.rate, simulator=settings.simulator(system),
                      record_every=args.record_every)
    s = summarize(system, result)
    print_summary(s)
    if out is not None:
        result.trajectory.meta.update(plan=str(args.plan), summary=s.__dict__)
        result.trajectory.save(out)
        print(f"  trajectory written to {out}")
    return 0


def estimates_or_squeeze(args) -> bool:
    return args.adapt or args.grasp_bias is not None or args.squeeze != 0.0


def _task(system, args):
    """The object task (:func:`~coop_pin.cli.common.task_name`; oscillations run for the whole ``--duration``)."""
    name = task_name(args.task, system, TASK_NAMES)
    if name in OSCILLATIONS:
        return make_oscillation(name, system.object_pose0, args.duration)
    return make_task(name, system.object_pose0, T=args.motion_time)


def _print_estimates(run, args) -> None:
    rot, disp = run.rotation_error[-1].max(), run.displacement_error[-1].max()
    mode = "adapted online" if args.adapt else "fixed (estimator as monitor only)"
    print(f"  grasp estimates {mode}: final errors {rot:.3e} rad, {disp:.3e} m; "
          f"PE monitor let {100 * run.excited.mean():.1f} % of the recorded instants update")
    print(f"  final internal wrench (Ker G part) {run.internal_force[-1]:.3e} N, {run.internal_torque[-1]:.3e} N m")
