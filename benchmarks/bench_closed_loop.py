"""Wall time of the dual-Panda cooperative closed loop at 1 kHz, and where it goes.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_closed_loop.py [--duration 10] [--repeats 3] [--out FILE]

Target (issue 13, kernel 5): 10 s of simulated time in <= 0.6 s of wall time on the 2-core
container (issue 4's was 2 s). Measured side by side in one process, the repeats of the
configurations interleaved so that a change of the machine's load hits them alike (median and
minimum over ``--repeats``); every configuration runs the ``lift`` task with position-based
impedance, semi-implicit Euler at the control period, Baumgarte (40, 400), every 100th instant
recorded:

1. the full loop in four configurations, the plant and the controllers with the coordinator each
   on the Python path or compiled (:data:`CONFIGS`): ``reference`` is the path the documented
   results come from (Pinocchio's ``constraintDynamics`` plant, the controllers' and the
   coordinator's Python code), ``fast`` the compiled Gauss (2.47) Simulator step (exact) with the
   compiled controllers and coordinator (per period one ``PositionImpedanceKernel`` call per
   arm and one ``CoordinatorKernel`` call); a configuration's Python parts run under
   ``coop_pin.reference(...)`` of their kernels;
2. its parts per control period: one plant step as the loop makes it (Pinocchio without the
   per-step singular-pose test, see ``LoopSettings.check_regular``, and with it; the compiled
   Gauss step with it), the two arm controllers and the coordinator on either path;
3. where the ``fast`` loop's time goes: its minimum wall time per period against the minima of
   its parts (the rest is the loop's own bookkeeping), and cProfile's top functions by own time
   (with cProfile's overhead, so shares, not microseconds).

The machine is shared: the 1-minute load average is recorded, and the process CPU time is
reported beside the wall time (CPU time is what the code costs; wall time also counts the
waits for a core).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import pstats  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from contextlib import nullcontext  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from coop_pin import kernels, load_scenario  # noqa: E402
from coop_pin.control import ArmMeasurement, ObjectCoordinator  # noqa: E402
from coop_pin.control.loop import holding_torques  # noqa: E402
from coop_pin.control.task_run import LoopSettings, make_controllers, run_task  # noqa: E402
from coop_pin.control.tasks import make_task  # noqa: E402

SCENARIO = Path(__file__).resolve().parents[1] / "robots" / "dual_panda_beam.toml"
TARGET_S = 0.6
CALLS = 2000
CONTROL_KERNELS = ("arm_terms", "position_impedance", "coordinator")
CONFIGS = {   # name -> (plant, controllers, settings, kernels run on the reference)
    "reference": ("Pinocchio constraintDynamics (Python-bound)", "Python (the reference)",
                  LoopSettings(), tuple(kernels.KERNELS)),
    "pinocchio_compiled_controllers": ("Pinocchio constraintDynamics (Python-bound)",
                                       "compiled (PositionImpedanceKernel, CoordinatorKernel)", LoopSettings(), ()),
    "gauss_python_controllers": ("compiled Gauss step", "Python (the reference)",
                                 LoopSettings(method="gauss"), CONTROL_KERNELS),
    "fast": ("compiled Gauss step", "compiled (PositionImpedanceKernel, CoordinatorKernel)",
             LoopSettings(method="gauss"), ()),
}


def on_reference(names):
    """``coop_pin.reference(*names)``, or no switch for no names."""
    return kernels.reference(*names) if names else nullcontext()
PROFILE_TOP = 12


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


def full_loops(system, task, duration, repeats) -> dict:
    """Per configuration: median and minimum wall time and process CPU time (s) of the whole loop,
    the repeats interleaved across configurations."""
    walls, cpus = {name: [] for name in CONFIGS}, {name: [] for name in CONFIGS}
    for _ in range(repeats):
        for name, (_, _, settings, forced) in CONFIGS.items():
            c0 = time.process_time()
            with on_reference(forced):
                walls[name].append(run_task(system, task, duration, settings, record_every=100,
                                            reachability=False).wall_time)
            cpus[name].append(time.process_time() - c0)
    out = {}
    for name, (plant, controllers, _, _) in CONFIGS.items():
        out[name] = {"plant": plant, "controllers": controllers,
                     "wall_median_s": float(np.median(walls[name])), "wall_min_s": float(np.min(walls[name])),
                     "cpu_median_s": float(np.median(cpus[name])), "cpu_min_s": float(np.min(cpus[name]))}
    return out


def profile(system, task, duration) -> list[dict]:
    """cProfile of the ``fast`` loop: the top functions by own time and their share of the run."""
    prof = cProfile.Profile()
    prof.enable()
    run_task(system, task, duration, CONFIGS["fast"][2], record_every=100, reachability=False)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(st[2] for st in stats.values())
    top = sorted(stats.items(), key=lambda kv: -kv[1][2])[:PROFILE_TOP]
    return [{"function": f"{Path(file).name}:{line}({fn})", "calls": int(st[1]), "own_share": st[2] / total,
             "cumulative_share": st[3] / total} for (file, line, fn), st in top]


def parts(system, task) -> dict:
    q, v = system.q0, [np.zeros(a.nv) for a in system.arms]
    coords = {}
    for name, forced in (("coordinator_python", CONTROL_KERNELS), ("coordinator_compiled", ())):
        coords[name] = ObjectCoordinator.from_system(system, task)
        with on_reference(forced):                      # the kernel is made (or not) at start
            coords[name].start([a.ee_pose(qi) for a, qi in zip(system.arms, q)])
    sp = coords["coordinator_python"](0.5)
    tau = holding_torques(system, q, v, sp)
    meas = [ArmMeasurement(0.5, qi, vi, s.wrench) for qi, vi, s in zip(q, v, sp)]
    timed = {name: (lambda c=c: c(0.5)) for name, c in coords.items()}
    for name, forced in (("controllers_python", CONTROL_KERNELS), ("controllers_compiled", ())):
        ctrls = make_controllers(system, LoopSettings())
        with on_reference(forced):                      # the kernels are made (or not) at reset
            for c, qi, vi in zip(ctrls, q, v):
                c.reset(qi, vi)
        timed[name] = lambda ctrls=ctrls: [c(m, s) for c, m, s in zip(ctrls, meas, sp)]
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
           "compiled_available": kernels.EXTENSION is not None, "duration_s": args.duration, "rate_hz": 1000.0,
           "repeats": args.repeats, "target_wall_s": TARGET_S}
    res.update(parts(system, task))
    res["load_average_1min_before"] = os.getloadavg()[0]
    res["loops"] = full_loops(system, task, args.duration, args.repeats)
    res["load_average_1min_after"] = os.getloadavg()[0]
    fast, ref = res["loops"]["fast"], res["loops"]["reference"]
    res["fast/reference_median"] = fast["wall_median_s"] / ref["wall_median_s"]
    res["fast/target_median"] = fast["wall_median_s"] / TARGET_S
    res["fast/target_min"] = fast["wall_min_s"] / TARGET_S
    steps = args.duration * res["rate_hz"]       # minima: the least disturbed by the shared machine's load
    per = res["fast_per_period_us"] = {"loop_min": 1e6 * fast["wall_min_s"] / steps,
                                       "coordinator_min": res["coordinator_compiled_min_us"],
                                       "controllers_min": res["controllers_compiled_min_us"],
                                       "plant_step_min": res["plant_step_gauss_min_us"]}
    per["rest_of_the_loop"] = per["loop_min"] - per["coordinator_min"] - per["controllers_min"] - per["plant_step_min"]
    res["fast_profile"] = profile(system, task, min(args.duration, 2.0))
    for k, val in res.items():
        print(f"{k:34s} {val:.4g}" if isinstance(val, float) else f"{k:34s} {val}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=args.out.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(res, f, indent=2)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
