"""``coop-pin demo``: the main job. Two Pandas lift and rotate the beam under closed-loop control.

Runs the thesis 3.4.1 setup (``robots/dual_panda_beam.toml``, task ``lift``: 0.2 m up and
30 degrees about the beam's long axis in 3 s, then hold) with the default controllers of
:func:`coop_pin.control.task_run.run_task`, prints the headline numbers and writes the
trajectory (``demo.npz``) and its playback (``demo.html``, opens offline in any browser).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coop_pin.model.errors import InputError

DEFAULT_SCENARIO = Path("robots") / "dual_panda_beam.toml"


def register(sub) -> None:
    p = sub.add_parser("demo", help="simulate the dual-Panda beam lift; write demo.npz and demo.html")
    p.add_argument("--scenario", default=str(DEFAULT_SCENARIO), help=f"scenario TOML (default {DEFAULT_SCENARIO})")
    p.add_argument("--task", default="lift", help="object task of coop_pin.control.tasks.TASKS (default lift)")
    p.add_argument("--duration", type=float, default=4.0, help="simulated seconds (default 4: 3 s motion, 1 s hold)")
    p.add_argument("--rate", type=float, default=1000.0, help="control rate, Hz (default 1000)")
    p.add_argument("--record-every", type=int, default=10, help="record every k-th control step (default 10)")
    p.add_argument("--out-dir", default=".", help="where demo.npz and demo.html go (default: here)")
    p.set_defaults(handler=cmd_demo)


def cmd_demo(args) -> int:
    from coop_pin.control.task_run import LoopSettings, kernel_wrenches, run_task, summarize
    from coop_pin.control.tasks import make_task
    from coop_pin.dynamics.system import load_scenario
    from coop_pin.viz import Ghost, export_html

    if args.record_every < 1:
        raise InputError("--record-every", args.record_every, "an integer >= 1")
    out = Path(args.out_dir)
    if not out.is_dir():
        raise FileNotFoundError(f"--out-dir {out} is not a directory")
    system = load_scenario(args.scenario)
    task = make_task(args.task, system.object_pose0)
    print(f"coop-pin demo: {system.name}, task {task.name!r} ({_describe(task)}), "
          f"{args.duration:g} s at {args.rate:g} Hz ...", flush=True)
    result = run_task(system, task, args.duration, LoopSettings(rate=args.rate), record_every=args.record_every)
    summary = summarize(system, result)
    _print_summary(summary)
    traj = result.trajectory
    traj.meta.update(scenario=str(args.scenario), task=task.name)
    npz = traj.save(out / "demo.npz")
    ghost = Ghost(result.object_pose_desired, np.asarray(system.object.box) * 1.02)
    html = export_html(system, traj, out / "demo.html", internal=kernel_wrenches(system, result),
                       ghosts={"desired": ghost})
    print(f"wrote {npz} ({len(traj.t)} samples) and {html.path} ({html.frames} frames, "
          f"{html.size_bytes / 1e6:.0f} MB): open it in a browser; replay with coop-pin play {npz} --live")
    return 0


def _describe(task) -> str:
    """E.g. ``move 0.20 m along (0, 0, 1), rotate 30 deg about (0, 1, 0), in 3 s``."""
    distance = float(np.linalg.norm(task.delta))
    direction = task.delta / distance if distance > 0 else task.delta
    return (f"move {distance:.2f} m along {_vec(direction)}, rotate {np.degrees(task.angle):.0f} deg about "
            f"{_vec(task.axis)}, in {task.T:g} s")


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.3g}" for x in np.asarray(v, dtype=float) + 0.0) + ")"


def _print_summary(s) -> None:
    print(f"  object tracking error  peak {s.position_error_peak:.2e} m, {s.orientation_error_peak:.2e} rad;"
          f" final {s.position_error_final:.2e} m, {s.orientation_error_final:.2e} rad")
    print(f"  peak internal wrench   {s.internal_force_peak:.2e} N, {s.internal_torque_peak:.2e} N m"
          "  (Ker G part (I - G^+ G) h of the EE wrenches)")
    print(f"  grasp residual         peak {s.residual_peak:.2e} (m and rad, log6 norm)")
    print(f"  real-time factor       {s.realtime_factor:.2f} (simulated s per wall-clock s; {s.wall_time:.1f} s wall)")
