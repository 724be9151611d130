"""coop_pin against MuJoCo on the same closed chain: time per step and what the soft weld costs.

Run from the repository root (needs the ``[mujoco]`` extra)::

    PYTHONPATH=src python benchmarks/bench_mujoco.py [--quick] [--out benchmarks/results/bench_mujoco.json]

For the dual-Panda beam and the three-arm plate, exported by :mod:`coop_pin.interop.mujoco`
(checked against Pinocchio to 1e-10), side by side in one process, interleaved repeats,
medians of the process CPU time per call (microseconds):

- MuJoCo: ``mj_step`` with Euler and with RK4, ``mj_forward`` (default weld settings);
- coop_pin: one :meth:`Simulator.step` of the exact closed chain -- the closed loop's plant
  (Pinocchio's constraint dynamics, semi-implicit Euler, Baumgarte (40, 400)), Gauss (2.47)
  with Euler and Gauss with RK4, all without projection -- and one ``constrained_dynamics``
  call (Gauss, Pinocchio);
- ratios coop_pin / MuJoCo (the compiled-core issue's target is <= 1.0).

Then the price of the soft weld at the scenario's q0, at rest (holding torques) and moving (a
random velocity on the closure, random torques): relative error of MuJoCo's weld wrenches and
joint accelerations against coop_pin's rigid solution for the default, stiff and exact-diagonal
presets, and MuJoCo's own rigid limit against coop_pin (should be ~1e-13); and the weld drift
after 1 s of holding torques (Euler, 1 ms). Results are printed as Markdown and written
atomically as JSON.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402  (BLAS threads must be fixed before numpy loads)
import dataclasses  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from coop_pin import Simulator, load_scenario  # noqa: E402
from coop_pin.model.files import atomic_write  # noqa: E402

try:
    import mujoco  # noqa: E402

    from coop_pin.interop.mujoco import PRESETS, compile_export, rigid_limit, set_state, weld_drift, weld_wrenches
except ImportError:          # the benchmark still imports (tests/test_benchmarks_import.py); main() refuses
    mujoco = None

SCENARIOS = ("dual_panda_beam", "tri_hetero_plate")
ROOT = Path(__file__).resolve().parents[1]


def cpu_us(fn, number: int) -> float:
    """Mean CPU time of this process per call of ``fn`` over ``number`` calls, microseconds."""
    t0 = time.process_time()
    for _ in range(number):
        fn()
    return (time.process_time() - t0) / number * 1e6


def timers(system):
    """name -> zero-argument callable, one step or call each, all at the same state."""
    q, v = system.q0, [np.zeros(a.nv) for a in system.arms]
    tau = [a.nonlinear_effects(qi, vi) for a, qi, vi in zip(system.arms, q, v)]
    out = {}
    for integrator in ("euler", "rk4"):
        export = compile_export(system, dataclasses.replace(PRESETS["default"], integrator=integrator), visuals=False)
        data = mujoco.MjData(export.model)
        set_state(system, export, data, q, v, tau)
        snapshot = (data.qpos.copy(), data.qvel.copy())

        def step(m=export.model, d=data, s=snapshot):
            d.qpos[:], d.qvel[:] = s                        # the same state every call
            mujoco.mj_step(m, d)

        out[f"mj_step {integrator}"] = step
    out["mj_forward"] = lambda m=export.model, d=data: mujoco.mj_forward(m, d)
    plants = {"loop plant (pinocchio, euler, baumgarte)": Simulator(system, "pinocchio", "euler", (40.0, 400.0),
                                                                    project=False, check_regular=False),
              "gauss euler": Simulator(system, "gauss", "euler", project=False),
              "gauss rk4": Simulator(system, "gauss", "rk4", project=False)}
    for name, sim in plants.items():
        out[f"coop_pin step {name}"] = lambda sim=sim: sim.step(q, v, tau, 1e-3)
    for method in ("gauss", "pinocchio"):
        out[f"constrained_dynamics {method}"] = lambda m=method: system.constrained_dynamics(
            q, v, tau, method=m, check_regular=m == "gauss")
    return out


def bench_timings(system, repeats: int, number: int) -> dict:
    fns = timers(system)
    samples = {name: [] for name in fns}
    for _ in range(repeats):                                 # interleaved: load changes hit all alike
        for name, fn in fns.items():
            samples[name].append(cpu_us(fn, number))
    us = {name: float(np.median(s)) for name, s in samples.items()}
    ratios = {"coop_pin loop plant / mj_step euler": us["coop_pin step loop plant (pinocchio, euler, baumgarte)"]
              / us["mj_step euler"],
              "coop_pin gauss euler / mj_step euler": us["coop_pin step gauss euler"] / us["mj_step euler"],
              "coop_pin gauss rk4 / mj_step rk4": us["coop_pin step gauss rk4"] / us["mj_step rk4"],
              "constrained_dynamics gauss / mj_forward": us["constrained_dynamics gauss"] / us["mj_forward"],
              "constrained_dynamics pinocchio / mj_forward": us["constrained_dynamics pinocchio"] / us["mj_forward"]}
    return {"us": us, "ratios": ratios}


def soft_weld_errors(system, seed=0) -> dict:
    """Relative wrench and joint-acceleration errors of each preset against coop_pin's rigid chain."""
    rng = np.random.default_rng(seed)
    q = system.q0
    rest_v = [np.zeros(a.nv) for a in system.arms]
    moving_v = system.project_velocity(q, [0.5 * rng.standard_normal(a.nv) for a in system.arms])
    states = {"rest": (rest_v, [a.nonlinear_effects(qi, vi) for a, qi, vi in zip(system.arms, q, rest_v)]),
              "moving": (moving_v, [a.nonlinear_effects(qi, vi) + 2.0 * rng.standard_normal(a.nv)
                                    for a, qi, vi in zip(system.arms, q, moving_v)])}
    out = {}
    for preset, settings in PRESETS.items():
        export = compile_export(system, settings, visuals=False)
        data = mujoco.MjData(export.model)
        for state, (v, tau) in states.items():
            ref = system.constrained_dynamics(q, v, tau)
            set_state(system, export, data, q, v, tau)
            h, rigid = weld_wrenches(export, data), rigid_limit(export, data)
            ddq = np.concatenate([data.qacc[s] for s in export.dof_arms])
            ddq_ref = np.concatenate(ref.ddq)
            out[f"{preset} {state}"] = {
                "wrench_rel": float(np.linalg.norm(h - ref.wrenches) / np.linalg.norm(ref.wrenches)),
                "ddq_rel": float(np.linalg.norm(ddq - ddq_ref) / max(np.linalg.norm(ddq_ref), 1e-12)),
                "ddq_abs": float(np.abs(ddq - ddq_ref).max()),
                "rigid_limit_wrench_abs": float(np.abs(rigid.wrenches - ref.wrenches).max())}
        out[f"{preset} drift after 1 s hold"] = hold_drift(system, export, states["rest"][1])
    return out


def hold_drift(system, export, tau, seconds=1.0) -> dict:
    data = mujoco.MjData(export.model)
    set_state(system, export, data, system.q0, [np.zeros(a.nv) for a in system.arms], tau)
    for _ in range(int(round(seconds / export.model.opt.timestep))):
        mujoco.mj_step(export.model, data)
    d = weld_drift(export, data).max(axis=0)
    return {"position_m": float(d[0]), "angle_rad": float(d[1])}


def machine() -> dict:
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        model = next((ln.split(":", 1)[1].strip() for ln in lscpu.splitlines() if ln.startswith("Model name")), "?")
    except (OSError, subprocess.CalledProcessError):
        model = platform.processor() or "?"
    return {"cpu": model, "cores": os.cpu_count(), "load_average_at_start": list(os.getloadavg()),
            "python": platform.python_version(), "numpy": np.__version__, "pinocchio": pin.__version__,
            "mujoco": mujoco.__version__}


def markdown(result) -> str:
    lines = []
    for name, r in result["scenarios"].items():
        lines += [f"### {name}", "", "| call | CPU us (median) |", "|---|---|"]
        lines += [f"| {k} | {v:.1f} |" for k, v in r["timings"]["us"].items()]
        lines += ["", "| ratio | value |", "|---|---|"]
        lines += [f"| {k} | {v:.2f} |" for k, v in r["timings"]["ratios"].items()]
        lines += ["", "| preset, state | wrench rel. err | ddq rel. err | MuJoCo rigid limit vs coop_pin (N) |",
                  "|---|---|---|---|"]
        for k, e in r["soft_weld"].items():
            if "drift" in k:
                lines.append(f"| {k} | drift {1e3 * e['position_m']:.4f} mm | {1e3 * e['angle_rad']:.4f} mrad | |")
            else:
                lines.append(f"| {k} | {e['wrench_rel']:.2%} | {e['ddq_rel']:.2%} | {e['rigid_limit_wrench_abs']:.1e} |")
        lines.append("")
    m = result["machine"]
    lines.append(f"Machine: {m['cpu']}, {m['cores']} cores, MuJoCo {m['mujoco']}, Pinocchio {m['pinocchio']}; "
                 f"1-min load average {m['load_average_at_start'][0]:.2f} at start, "
                 f"{result['load_average_at_end'][0]:.2f} at the end.")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (smoke run)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_mujoco.json"))
    args = ap.parse_args(argv)
    if mujoco is None:
        print("bench_mujoco: MuJoCo is not installed: pip install 'coop_pin[mujoco]'", file=sys.stderr)
        return 2
    repeats, number = (3, 30) if args.quick else (9, 200)
    result = {"machine": machine(), "repeats": repeats, "calls_per_repeat": number, "scenarios": {}}
    for name in SCENARIOS:
        print(f"{name}...", flush=True)
        system = load_scenario(ROOT / "robots" / f"{name}.toml")
        result["scenarios"][name] = {"timings": bench_timings(system, repeats, number),
                                     "soft_weld": soft_weld_errors(system)}
    result["load_average_at_end"] = list(os.getloadavg())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out, lambda f: json.dump(result, f, indent=2), binary=False, shared=True)
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
