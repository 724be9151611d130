"""Wall time of the dual-Panda cooperative closed loop at 1 kHz, and where it goes.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_closed_loop.py [--duration 10] [--repeats 3] [--out FILE]

Target (issue 4): 10 s of simulated time in <= 2 s of wall time on the 2-core container.
Measured side by side in one process (median and minimum over ``--repeats``):

1. the full loop (``lift`` task, position-based impedance, Pinocchio constraint dynamics,
   semi-implicit Euler at the control period, Baumgarte (40, 400), recording every 100th
   instant: the default :class:`LoopSettings`), and the same with the Gauss (2.47) plant;
2. its parts per control period: one plant step as the loop makes it (Pinocchio without the
   per-step singular-pose test, see ``LoopSettings.check_regular``; with it for comparison;
   Gauss with it), the two arm controllers, the coordinator.

The machine is shared: the 1-minute load average is recorded, and the process CPU time is
reported beside the wall time (CPU time is what the code costs; wall time also counts the
waits for a core).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from coop_pin import load_scenario  # noqa: E402
from coop_pin.control import ArmMeasurement, ObjectCoordinator  # noqa: E402
from coop_pin.control.loop import holding_torques  # noqa: E402
from coop_pin.control.task_run import LoopSettings, make_controllers, run_task  # noqa: E402
from coop_pin.control.tasks import make_task  # noqa: E402

SCENARIO = Path(__file__).resolve().parents[1] / "robots" / "dual_panda_beam.toml"
TARGET_S = 2.0
CALLS = 2000


def per_call_us(fn, calls=CALLS, repeats=5) -> tuple[float, float]:
    """(median, min) over ``repeats`` of the mean time of one call, microseconds; the minimum is
    the least disturbed by other jobs on the shared machine (timeit's convention)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - t0) / calls * 1e6)
    return float(np.median(times)), float(np.min(times))


def full_loop(system, task, duration, repeats, method) -> dict:
    """Median and minimum wall time and process CPU time (s) of the whole loop."""
    settings = LoopSettings(method=method)
    walls, cpus = [], []
    for _ in range(repeats):
        c0 = time.process_time()
        walls.append(run_task(system, task, duration, settings, record_every=100, reachability=False).wall_time)
        cpus.append(time.process_time() - c0)
    return {f"wall_{method}_median_s": float(np.median(walls)), f"wall_{method}_min_s": float(np.min(walls)),
            f"cpu_{method}_median_s": float(np.median(cpus)), f"cpu_{method}_min_s": float(np.min(cpus))}


def parts(system, task) -> dict:
    q, v = system.q0, [np.zeros(a.nv) for a in system.arms]
    coord = ObjectCoordinator.from_system(system, task)
    coord.start([a.ee_pose(qi) for a, qi in zip(system.arms, q)])
    sp = coord(0.5)
    tau = holding_torques(system, q, v, sp)
    ctrls = make_controllers(system, LoopSettings())
    for c, qi, vi in zip(ctrls, q, v):
        c.reset(qi, vi)
    meas = [ArmMeasurement(0.5, qi, vi, s.wrench) for qi, vi, s in zip(q, v, sp)]
    timed = {"coordinator": lambda: coord(0.5),
             "controllers": lambda: [c(m, s) for c, m, s in zip(ctrls, meas, sp)]}
    sims = {"pinocchio": LoopSettings().simulator(system),
            "pinocchio_checked": LoopSettings(check_regular=True).simulator(system),
            "gauss": LoopSettings(method="gauss").simulator(system)}
    for name, sim in sims.items():
        timed[f"plant_step_{name}"] = lambda sim=sim: sim.step(q, v, tau, 1e-3)
    out = {}
    for name, fn in timed.items():
        out[f"{name}_median_us"], out[f"{name}_min_us"] = per_call_us(fn, calls=CALLS // 2)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON (atomically)")
    args = ap.parse_args(argv)
    system = load_scenario(SCENARIO)
    task = make_task("lift", system.object_pose0)
    res = {"machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}",
           "duration_s": args.duration, "rate_hz": 1000.0, "target_wall_s": TARGET_S}
    res.update(parts(system, task))
    res["load_average_1min_before"] = os.getloadavg()[0]
    for method in ("pinocchio", "gauss"):
        res.update(full_loop(system, task, args.duration, args.repeats, method))
    res["load_average_1min_after"] = os.getloadavg()[0]
    res["ratio_to_target_median"] = res["wall_pinocchio_median_s"] / TARGET_S
    res["ratio_to_target_min"] = res["wall_pinocchio_min_s"] / TARGET_S
    for k, val in res.items():
        print(f"{k:26s} {val:.4g}" if isinstance(val, float) else f"{k:26s} {val}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=args.out.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(res, f, indent=2)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
