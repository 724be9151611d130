"""A grasp-wrench box that the thesis' closed loop leaves and a plan keeps: the dual-Panda lift, fast.

Run from the repository root::

    PYTHONPATH=src python studies/planner_grasp_box.py [--motion-time 0.5] [--dt 0.02] [--share 0.85] [--out FILE]

The thesis' loop tracks the ``lift`` task's quintic (0.2 m and 30 degrees) exactly, and its load
distribution is free of internal wrench, so each Panda's grasp carries half of the beam's weight
and of its inertial force at the quintic's acceleration: over 0.5 s the force along the EE's z
axis peaks well above the static share ``m g / 2``. A plan ends at the same pose at rest but may
lift with a flatter acceleration. On ``dual_panda_beam``:

1. the thesis' closed loop (section 3.4.1's gains, 1 kHz, exact plant, every step recorded): the
   peak of each grasp's ``f_z`` in its EE frame; the box is ``--share`` of it on ``f_z`` alone
   (the other components free);
2. plans with the ``mixed`` weights: without the box and with it, integrated by RK4, and with the
   box by Euler (:data:`coop_pin.optimal.problem.INTEGRATORS`); per plan the solver's report
   (``box_excess``: the box as Gauss' wrenches at the knots read it), the peak ``f_z`` at the
   knots, the knots' closure drift, the torques against the limits, the final object pose error;
3. each plan executed in the 1 kHz closed loop on the exact plant
   (:func:`coop_pin.optimal.execution.run_plan`), every step recorded: the peak ``f_z`` the plant's
   grasps carry and the object's peak error against the plan.

Writes ``studies/results/planner_grasp_box_dual_panda_beam.json``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
from dataclasses import asdict  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from coop_pin import load_scenario  # noqa: E402
from coop_pin.control.task_run import object_pose_errors, pose_errors, run_task  # noqa: E402
from planner_lift import FREE, RESULTS, lift, torque_stats, wrench_stats  # noqa: E402

SCENARIO = "dual_panda_beam"
COMPONENT = 2          # f_z of [f; t] in the EE frame: the component the lift's acceleration loads
PLANS = (("mixed, no box", False, "rk4"), ("mixed, f_z boxed", True, "rk4"), ("mixed, f_z boxed", True, "euler"))


def stacked(system, traj) -> np.ndarray:
    """A trajectory's joint positions stacked, shape (T, nv) (its ``q`` is (T, N, max nq), padded)."""
    return np.array([np.concatenate([qk[i, :arm.nv] for i, arm in enumerate(system.arms)]) for qk in traj.q])


def thesis_row(system, task) -> dict:
    """The thesis' closed loop on ``task``: peak grasp wrench per component (EE frame) and torques."""
    result = run_task(system, task, task.T, record_every=1, progress=False)
    traj = result.trajectory
    tau = np.array([np.concatenate([tk[i, :arm.nv] for i, arm in enumerate(system.arms)]) for tk in result.tau])
    dp, da = object_pose_errors(traj.object_pose[-1:], pin.SE3ToXYZQUAT(task(task.T).pose))
    return {"name": "thesis closed loop", "grasp_wrench_peak": wrench_stats(system, stacked(system, traj),
                                                                           traj.wrenches)["grasp_wrench_peak"],
            "torque": torque_stats(system, tau), "final_position_error": float(dp[0]),
            "final_orientation_error": float(da[0])}


def closure_drift(system, plan) -> float:
    """The largest position error of EE 2..N against their grasps on arm 1's object pose over the
    plan's knots, m (:class:`coop_pin.optimal.costs.ClosureDrift` without its weight)."""
    from coop_pin.optimal import costs as C
    from coop_pin.optimal.knot import Knot

    term = C.ClosureDrift(1.0, system.N)
    return float(max(np.linalg.norm(term.residual(Knot(system, x, None, None)).reshape(-1, 2, 3)[:, 0], axis=1).max()
                     for x in np.c_[plan.q, plan.v]))


def plan_row(system, task, dt, name, box, integrator) -> dict:
    """A ``mixed`` plan of ``task`` with the grasp box ``box`` (6,) or None, and its execution."""
    from coop_pin.optimal import PRESETS, plan_task, plan_trajectory, run_plan

    plan = plan_task(system, task, dt, PRESETS["mixed"], box, max_iter=300, progress=False, integrator=integrator)
    knots = wrench_stats(system, plan.q, plan_trajectory(system, plan).wrenches)["grasp_wrench_peak"]
    dp, da = object_pose_errors(plan.object_pose[-1:], pin.SE3ToXYZQUAT(task(task.T).pose))
    run = run_plan(system, plan, record_every=1, progress=False)
    ep, _ = pose_errors(run)
    executed = wrench_stats(system, stacked(system, run.trajectory), run.trajectory.wrenches)["grasp_wrench_peak"]
    return {"name": name, "integrator": integrator, "grasp_wrench_limit": box, "report": asdict(plan.report),
            "knots_grasp_wrench_peak": knots, "closure_drift": closure_drift(system, plan),
            "torque": torque_stats(system, plan.tau), "final_position_error": float(dp[0]),
            "final_orientation_error": float(da[0]),
            "executed": {"grasp_wrench_peak": executed, "position_error_peak": float(ep.max())}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--motion-time", type=float, default=0.5, help="the lift's duration, s (default 0.5)")
    parser.add_argument("--dt", type=float, default=0.02, help="knot spacing, s (default 0.02)")
    parser.add_argument("--share", type=float, default=0.85,
                        help="the box on f_z as a share of the thesis loop's peak (default 0.85)")
    parser.add_argument("--out", type=Path, default=RESULTS / f"planner_grasp_box_{SCENARIO}.json")
    args = parser.parse_args(argv)
    system = load_scenario(SCENARIO)
    task = lift(system, args.motion_time)
    thesis = thesis_row(system, task)
    box = [FREE] * 6
    box[COMPONENT] = args.share * thesis["grasp_wrench_peak"][COMPONENT]
    static = system.object.mass * np.linalg.norm(system.gravity) / system.N
    rows = [thesis]
    for name, boxed, integrator in PLANS:
        rows.append(plan_row(system, task, args.dt, name, box if boxed else None, integrator))
        print(name, integrator, json.dumps(rows[-1]["report"]), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"scenario": SCENARIO, "T": args.motion_time, "dt": args.dt, "share": args.share,
                       "component": COMPONENT, "box": box, "static_share": static, "rows": rows}, indent=1)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    os.replace(tmp, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
