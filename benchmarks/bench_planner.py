"""Solve time of the planner (coop_pin.optimal) and where it goes.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_planner.py [--full] [--out FILE]

1. per knot of the dual-Panda lift: the action model's ``calc`` and ``calcDiff`` (mean over the
   knots of one problem, from the standing start), and inside ``calcDiff`` the share of the
   dynamics' derivatives (:func:`coop_pin.optimal.derivatives.dynamics_derivatives`: the exact ones
   where ``system.dynamics_derivatives`` exists, else finite differences of Gauss in one batch);
2. box-FDDP solves from the standing start to Crocoddyl's default stopping criterion (the
   ``min-torque`` weights): the ``lift`` task on the dual Panda at 10 ms knots for horizons of
   0.5 and 1 s (with ``--full`` also 2 and 3 s: the 300-knot target case), and for N = 2, 3
   (``dual_panda_beam``, ``tri_hetero_plate``) at 0.5 s; iterations, solve time, time per
   iteration, converged or not, and which derivatives ran.

Writes ``benchmarks/results/bench_planner.json``; ``benchmarks/tables.py`` formats it into
docs/planner.md. The machine is shared: CPU time is reported beside wall time.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from coop_pin import load_scenario  # noqa: E402
from coop_pin.control.tasks import make_task  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "bench_planner.json"
DT = 0.01
HORIZONS, FULL_HORIZONS = (0.5, 1.0), (2.0, 3.0)
ARMS = {2: "dual_panda_beam", 3: "tri_hetero_plate"}


def knot_times(system, T=0.5) -> dict:
    """Mean wall and CPU time per knot of calc, calcDiff and the dynamics' derivatives, ms."""
    from coop_pin.optimal import build_problem
    from coop_pin.optimal.derivatives import dynamics_derivatives

    problem = build_problem(system, make_task("lift", system.object_pose0, T=T), DT)
    xs, us = [problem.x0] * (problem.T + 1), problem.quasiStatic([problem.x0] * problem.T)
    out = {}
    for name, work in (("calc", lambda: problem.calc(xs, us)), ("calcDiff", lambda: problem.calcDiff(xs, us))):
        wall, cpu = _timed(work)
        out[name] = {"wall_ms": 1e3 * wall / problem.T, "cpu_ms": 1e3 * cpu / problem.T}
    nv = len(us[0])

    def derivatives():
        for x, u in zip(xs, us):
            dynamics_derivatives(system, x[:nv], x[nv:], u, (20.0, 100.0))
    wall, cpu = _timed(derivatives)
    out["derivatives"] = {"wall_ms": 1e3 * wall / problem.T, "cpu_ms": 1e3 * cpu / problem.T,
                          "kind": "exact"}
    return out


def _timed(work):
    w, c = time.perf_counter(), time.process_time()
    work()
    return time.perf_counter() - w, time.process_time() - c


def solve_row(scenario: str, T: float) -> dict:
    """One planned lift from the standing start: the solver's report and the CPU time."""
    from coop_pin.optimal import plan_task

    system = load_scenario(scenario)
    task = make_task("lift", system.object_pose0, T=T)
    cpu = time.process_time()
    plan = plan_task(system, task, DT, max_iter=300, progress=False)
    cpu = time.process_time() - cpu
    final = pin.XYZQUATToSE3(plan.object_pose[-1])
    target = task(T).pose
    return {"scenario": scenario, "N": system.N, "nv": int(plan.q.shape[1]), "T": T, "knots": len(plan.tau),
            **asdict(plan.report), "cpu_time": cpu,
            "final_position_error": float(np.linalg.norm(final.translation - target.translation)),
            "final_orientation_error": float(np.linalg.norm(pin.log3(final.rotation @ target.rotation.T)))}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--full", action="store_true", help="also the 2 s and 3 s horizons (minutes)")
    parser.add_argument("--out", type=Path, default=OUT, help=f"results file (default {OUT})")
    args = parser.parse_args(argv)
    import crocoddyl

    rows = [solve_row(ARMS[2], T) for T in HORIZONS + (FULL_HORIZONS if args.full else ())]
    rows += [solve_row(ARMS[N], HORIZONS[0]) for N in ARMS if N != 2]
    for r in rows:
        print(f"{r['scenario']} T = {r['T']} s ({r['knots']} knots): {r['iterations']} iterations, "
              f"{r['solve_time']:.2f} s ({1e3 * r['time_per_iteration']:.0f} ms/iteration), "
              f"converged {r['converged']}, {r['derivatives']}")
    knots = knot_times(load_scenario(ARMS[2]))
    print("per knot (ms):", json.dumps(knots))
    result = {"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                          "python": platform.python_version(), "numpy": np.__version__,
                          "pinocchio": pin.__version__, "crocoddyl": crocoddyl.__version__},
              "dt": DT, "per_knot": knots, "solves": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
