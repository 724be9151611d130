"""Microseconds per closed-chain dynamics call: Gauss (2.47) vs own KKT (2.58) vs Pinocchio.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_dynamics.py [--quick] [--out benchmarks/results/bench_dynamics.json]

Part 1: ``system.constrained_dynamics`` for N = 2, 3, 4, 8 Franka Pandas on a circle around a
disc, chain closed by IK, at one random consistent state. The three methods are timed side by
side in one run (interleaved repeats, medians). Gauss runs with its regularity check (it needs
M^Lambda); KKT and Pinocchio without (they do not); each method is also timed with the check
flipped, which gives the cost of ``check_regular``. Times are CPU time of this process
(``time.process_time``), medians of interleaved repeats; wall-clock medians are listed too.
Part 2: the object-level ODE (``ObjectLevelModel``) for N = 2 ... 1024 end effectors: one
Gauss solve and one RK4 step, with the scaling exponent fitted on N = 8 ... 64 (the issue's
range, still overhead-dominated) and on N = 64 ... 1024 (where the O(N) work shows).
The results (and the machine) are printed as Markdown and written atomically as JSON.

BLAS runs single-threaded (``OPENBLAS_NUM_THREADS=1`` unless set): on this shared 2-core box
multi-threaded OpenBLAS makes a 110 x 110 solve 40x slower (5.4 ms instead of 0.14 ms).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402  (BLAS threads must be fixed before numpy loads)
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from scipy.linalg import block_diag  # noqa: E402

from coop_pin import kernels  # noqa: E402
from coop_pin.dynamics import ObjectLevelModel, ObjectState  # noqa: E402
from coop_pin.dynamics.pinocchio_ref import chain_for  # noqa: E402
from coop_pin.dynamics.system import CooperativeSystem  # noqa: E402
from coop_pin.model.arm import Arm  # noqa: E402
from coop_pin.model.spatial import se3_from_xyz_rpy  # noqa: E402
from coop_pin.model.system import RigidObject  # noqa: E402
from coop_pin.sim.object_level_stepping import object_level_step  # noqa: E402

METHODS = ("gauss", "kkt", "pinocchio")
PANDA_Q0 = np.array([0.0, 0.3, 0.0, -1.8, 0.0, 2.1, 0.8])


def panda_ring(N: int, base_radius=0.8, grasp_radius=0.25, height=0.45) -> CooperativeSystem:
    """N Pandas on a circle facing a 3 kg disc (radius 0.3 m), grasped from above, chain closed by IK."""
    arms, grasps = [], []
    for i in range(N):
        th = 2 * np.pi * i / N
        c, s = np.cos(th), np.sin(th)
        arms.append(Arm.from_robot("panda", base=se3_from_xyz_rpy([base_radius * c, base_radius * s, 0], [0, 0, th + np.pi])))
        grasps.append(se3_from_xyz_rpy([grasp_radius * c, grasp_radius * s, 0], [np.pi, 0, th + np.pi]))
    disc = RigidObject(3.0, np.diag([0.0676, 0.0676, 0.135]), np.array([0.6, 0.6, 0.02]))
    system = CooperativeSystem(arms, disc, grasps, name=f"panda_ring_{N}")
    system.object_pose0 = se3_from_xyz_rpy([0, 0, height], [0, 0, 0])
    system.q0 = system.close_chain(q_guess=[PANDA_Q0] * N)
    return system


def median_us(fn, number: int, clock=time.process_time) -> float:
    """Mean time of ``number`` calls in microseconds; CPU time of this process by default
    (on a shared machine wall time mostly measures the other jobs)."""
    t0 = clock()
    for _ in range(number):
        fn()
    return (clock() - t0) / number * 1e6


def bench_arms(Ns, repeats, number, seed=0):
    rows = []
    for N in Ns:
        system = panda_ring(N)
        rng = np.random.default_rng(seed)
        q = system.q0
        v = system.project_velocity(q, [rng.normal(scale=0.5, size=7) for _ in range(N)])
        tau = [rng.uniform(-0.3, 0.3, 7) * a.effort_limit for a in system.arms]
        calls = {m: (lambda m=m: system.constrained_dynamics(q, v, tau, method=m, check_regular=(m == "gauss")))
                 for m in METHODS}
        flipped = {m: (lambda m=m: system.constrained_dynamics(q, v, tau, method=m, check_regular=(m != "gauss")))
                   for m in METHODS}
        res = {m: f() for m, f in calls.items()}
        scale = np.abs(res["gauss"].wrenches).max()
        agree = {m: float(np.abs(res[m].wrenches - res["gauss"].wrenches).max() / scale) for m in ("kkt", "pinocchio")}
        samples = {m: [] for m in METHODS}
        wall = {m: [] for m in METHODS}
        check = {m: [] for m in METHODS}              # checked minus unchecked, per repeat
        for _ in range(repeats):                      # interleaved: load changes hit all methods alike
            for m in METHODS:
                samples[m].append(median_us(calls[m], number))
                wall[m].append(median_us(calls[m], number // 3 + 1, time.perf_counter))
                other = median_us(flipped[m], number)
                check[m].append(samples[m][-1] - other if m == "gauss" else other - samples[m][-1])
        us = {m: float(np.median(samples[m])) for m in METHODS}
        raw = raw_constraint_dynamics(system, q, v, tau)
        raw_us = float(np.median([median_us(raw, number) for _ in range(repeats)]))
        rows.append({"N": N, "us": us, "raw_constraintDynamics_us": raw_us, "wall_us": {m: float(np.median(wall[m])) for m in METHODS},
                     "gauss/pinocchio": us["gauss"] / us["pinocchio"],
                     "gauss/kkt": us["gauss"] / us["kkt"], "rel_wrench_diff": agree,
                     "check_regular_us": {m: float(np.median(check[m])) for m in METHODS},
                     "condition": res["gauss"].condition})
        print(f"  N={N}: " + ", ".join(f"{m} {us[m]:.1f} us" for m in METHODS), flush=True)
    return rows


def raw_constraint_dynamics(system, q, v, tau):
    """The bare ``pin.constraintDynamics`` call of the pinocchio method (no conversions)."""
    ch = chain_for(system)
    n = ch.n
    qc, vc, tc = np.zeros(ch.model.nq), np.zeros(ch.model.nv), np.zeros(ch.model.nv)
    qc[:n], vc[:n], tc[:n] = np.concatenate(q), np.concatenate(v), np.concatenate(tau)
    qc[n:] = pin.SE3ToXYZQUAT(system.object_pose(q))
    return lambda: pin.constraintDynamics(ch.model, ch.data, qc, vc, tc, ch.cmodels, ch.cdatas, ch.settings)


def object_level_model(N: int, seed=0):
    rng = np.random.default_rng(seed)
    M = np.array([block_diag(m * np.eye(3), np.diag(rng.uniform(0.05, 0.2, 3))) for m in rng.uniform(1, 5, N)])
    th = 2 * np.pi * np.arange(N) / N
    points = np.stack([0.3 * np.cos(th), 0.3 * np.sin(th), np.zeros(N)], axis=1)
    model = ObjectLevelModel(3.0, np.diag([0.0676, 0.0676, 0.135]), points, M)
    state = ObjectState(np.zeros(3), np.array([1.0, 0, 0, 0]), rng.normal(scale=0.3, size=6))
    return model, state, rng.normal(scale=5, size=(N, 6))


def bench_object_level(Ns, repeats, number):
    rows = []
    for N in Ns:
        model, state, h = object_level_model(N)
        def solve(model=model, state=state, h=h):
            return model.solve(state, h)

        def step(model=model, state=state, h=h):
            return object_level_step(model, state, lambda t, s: h, 0.0, 1e-3)

        s_us = float(np.median([median_us(solve, number) for _ in range(repeats)]))
        k_us = float(np.median([median_us(step, max(number // 4, 1)) for _ in range(repeats)]))
        rows.append({"N": N, "solve_us": s_us, "rk4_step_us": k_us})
        print(f"  N={N}: solve {s_us:.1f} us, RK4 step {k_us:.1f} us", flush=True)
    return rows


def exponent(rows, key, lo=8, hi=64) -> float:
    pts = [(r["N"], r[key]) for r in rows if lo <= r["N"] <= hi]
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def machine() -> dict:
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        model = next((ln.split(":", 1)[1].strip() for ln in lscpu.splitlines() if ln.startswith("Model name")), "?")
    except (OSError, subprocess.CalledProcessError):
        model = platform.processor() or "?"
    return {"cpu": model, "cores": os.cpu_count(), "load_average_at_start": list(os.getloadavg()),
            "blas_threads": os.environ["OPENBLAS_NUM_THREADS"],
            "python": platform.python_version(), "numpy": np.__version__, "pinocchio": pin.__version__}


def write_json_atomic(path: Path, payload: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(payload, f, indent=2)
    os.replace(tmp, path)


def markdown(result) -> str:
    lines = ["| N arms | gauss (us) | kkt (us) | pinocchio (us) | of which constraintDynamics (us) | gauss / pinocchio | gauss / kkt | wall: gauss, kkt, pinocchio (us) | check_regular: gauss, kkt, pinocchio (us) | max rel. wrench diff (kkt, pin) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["arms"]:
        u, w, d, c = r["us"], r["wall_us"], r["rel_wrench_diff"], r["check_regular_us"]
        lines.append(f"| {r['N']} | {u['gauss']:.1f} | {u['kkt']:.1f} | {u['pinocchio']:.1f} | "
                     f"{r['raw_constraintDynamics_us']:.1f} | "
                     f"{r['gauss/pinocchio']:.2f} | {r['gauss/kkt']:.2f} | {w['gauss']:.0f}, {w['kkt']:.0f}, {w['pinocchio']:.0f} | "
                     f"{c['gauss']:.0f}, {c['kkt']:.0f}, {c['pinocchio']:.0f} | "
                     f"{d['kkt']:.1e}, {d['pinocchio']:.1e} |")
    lines += ["", "| N end effectors | Gauss solve (us) | RK4 step (us) |", "|---|---|---|"]
    lines += [f"| {r['N']} | {r['solve_us']:.1f} | {r['rk4_step_us']:.1f} |" for r in result["object_level"]]
    e = result["exponents"]
    lines += ["", f"Fitted exponent t ~ N^k on N = 8..64: solve k = {e['solve']:.2f}, RK4 step k = {e['rk4_step']:.2f}; "
              f"on N = 2..64: solve k = {e['solve_all']:.2f}; RK4 step on N = 64..1024: k = {e['rk4_step_large']:.2f}.",
              f"Machine: {result['machine']['cpu']}, {result['machine']['cores']} cores, "
              f"1-min load average {result['machine']['load_average_at_start'][0]:.2f} at start, "
              f"{result['load_average_at_end'][0]:.2f} at the end."]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (smoke run)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_dynamics.json"))
    args = ap.parse_args(argv)
    repeats, number = (3, 50) if args.quick else (9, 300)
    result = {"machine": machine(), "repeats": repeats, "calls_per_repeat": number,
              "gauss_compiled": kernels.compiled("gauss")}     # which gauss the numbers time
    print("closed chain of real arms (constrained_dynamics):", flush=True)
    result["arms"] = bench_arms((2, 3, 4, 8), repeats, number)
    print("object-level ODE:", flush=True)
    result["object_level"] = bench_object_level((2, 4, 8, 16, 32, 64, 256, 1024), repeats, number)
    ol = result["object_level"]
    result["exponents"] = {"solve": exponent(ol, "solve_us"), "rk4_step": exponent(ol, "rk4_step_us"),
                           "solve_all": exponent(ol, "solve_us", 2, 64),
                           "rk4_step_large": exponent(ol, "rk4_step_us", 64, 1024)}
    result["load_average_at_end"] = list(os.getloadavg())
    write_json_atomic(args.out, result)
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
