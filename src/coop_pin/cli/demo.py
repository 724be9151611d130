"""``coop-pin demo``: the main job. Two Pandas lift and rotate the beam under closed-loop control.

Runs the thesis 3.4.1 setup (the shipped scenario ``dual_panda_beam``, task ``lift``: 0.2 m up
and 30 degrees about the beam's long axis in 3 s, then hold) with the default controllers of
:func:`coop_pin.control.task_run.run_task`, prints the run summary (the one of ``coop-pin
simulate``) and writes the trajectory (``demo.npz``) and its playback (``demo.html``, opens
offline in any browser). Works from any folder: the scenario ships with the package.
"""

from __future__ import annotations

import numpy as np

from coop_pin.cli.common import finite, output_folder, print_header, print_summary
from coop_pin.cli.inspect import SCENARIO_HELP
from coop_pin.model.errors import InputError

DEFAULT_SCENARIO = "dual_panda_beam"


def register(sub) -> None:
    p = sub.add_parser("demo", help="simulate the dual-Panda beam lift; write demo.npz and demo.html")
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, help=f"{SCENARIO_HELP} (default {DEFAULT_SCENARIO})")
    p.add_argument("--task", default="lift", help="object task of coop_pin.control.tasks.TASKS (default lift)")
    p.add_argument("--duration", type=finite, default=4.0,
                   help="simulated time, s (default 4: 3 s motion, 1 s hold)")
    p.add_argument("--rate", type=finite, default=1000.0, help="control rate, Hz (default 1000)")
    p.add_argument("--record-every", type=int, default=10, help="record every k-th control step (default 10)")
    p.add_argument("--out-dir", default=".", help="existing folder for demo.npz and demo.html (default: here)")
    p.set_defaults(handler=cmd_demo)


def cmd_demo(args) -> int:
    from coop_pin.control.task_run import LoopSettings, kernel_wrenches, run_task, summarize
    from coop_pin.control.tasks import make_task
    from coop_pin.dynamics.system import load_scenario
    from coop_pin.viz import Ghost, export_html

    if args.record_every < 1:
        raise InputError("--record-every", args.record_every, "an integer >= 1")
    out = output_folder("--out-dir", args.out_dir)
    settings = LoopSettings(rate=args.rate)
    settings.check(args.duration)
    system = load_scenario(args.scenario)
    task = make_task(args.task, system.object_pose0)
    print_header(system, task, settings, args.duration)
    result = run_task(system, task, args.duration, settings, record_every=args.record_every)
    print_summary(summarize(system, result))
    traj = result.trajectory
    traj.meta.update(task=task.name)
    npz = traj.save(out / "demo.npz")
    ghost = Ghost(result.object_pose_desired, np.asarray(system.object.box) * 1.02)
    html = export_html(system, traj, out / "demo.html", internal=kernel_wrenches(system, result),
                       ghosts={"desired": ghost})
    print(f"wrote {npz} ({len(traj.t)} samples) and {html.path} ({html.frames} frames, "
          f"{html.size_bytes / 1e6:.0f} MB): open it in a browser; replay with coop-pin play {npz} --live")
    return 0
