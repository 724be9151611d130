"""The compiled core against the issue's targets: Gauss (2.47) vs bare constraintDynamics, the
batched solve, one Simulator step vs MuJoCo's mj_step; a profile where a target is missed.

Run from the repository root (with the extension built, e.g. README's install command)::

    PYTHONPATH=src python benchmarks/bench_compiled.py [--quick] [--out benchmarks/results/bench_compiled.json]

1. ``constrained_dynamics(method="gauss")`` (the public call, compiled), the same through the
   simulator's stacked entry, the bare kernel call, the Python reference, and the bare
   ``pin.constraintDynamics`` of the pinocchio method on the same chain: N = 2, 3, 8 Pandas
   on a ring (bench_dynamics.panda_ring). Targets: public gauss / constraintDynamics <= 0.5 at
   N = 2 and 3, <= 0.35 at N = 8.
2. ``gauss_batch`` at N = 2 on one thread: states/s (target >= 200,000).
3. One ``Simulator.step`` on the dual-Panda beam (robots/dual_panda_beam.toml): semi-implicit
   Euler + Baumgarte vs MuJoCo ``mj_step`` (Euler), RK4 with projection vs ``mj_step`` (RK4),
   targets <= 1.0. MuJoCo runs coop_pin.interop.mujoco's export of the same system (arms from
   the same URDFs, the beam as a free body, one default weld per grasp, contacts off, no
   visuals), 1 ms step, from the same state and torques: coop_pin steps from it at every call,
   MuJoCo's data advance in place and are put back to it before every repeat (each repeat is
   ``number // 4`` steps, 0.5 s in a full run: left to run on for 4.5 s, the soft-weld plant
   under these constant torques went unstable at t = 2.6 s and MuJoCo reset itself).
4. Profile: the C++ work, the binding's and the Python side's share of one call at N = 2, and
   for scale the two Pinocchio passes that the kernel's fused recursion replaces.

All timings are CPU time of this process (``time.process_time``), medians of interleaved
repeats, side by side in one run; ratios are of medians. Results (and the machine) are printed
as Markdown and written atomically as JSON beside the table (``.md``).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402  (BLAS threads must be fixed before numpy loads)
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))   # the sibling benchmark's chains and helpers
from bench_dynamics import machine, median_us, panda_ring, raw_constraint_dynamics, write_json_atomic  # noqa: E402
from coop_pin import kernels  # noqa: E402
from coop_pin.dynamics import compiled, gauss_batch, gauss_dynamics, load_scenario, stack_for  # noqa: E402
from coop_pin.dynamics.solve import stacked_dynamics  # noqa: E402
from coop_pin.sim.simulator import Simulator  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"gauss_2": 0.5, "gauss_3": 0.5, "gauss_8": 0.35, "batch_states_per_s": 200_000.0,
           "euler_step": 1.0, "rk4_step": 1.0}
BAUMGARTE = (40.0, 400.0)          # 1/s, 1/s^2: time constant 0.05 s
DT = 1e-3


def medians(fns: dict, repeats: int, number: int, setup=None) -> dict:
    """Median us per call of each function, repeats interleaved so load changes hit all alike;
    ``setup()`` (untimed) before every repeat."""
    samples = {k: [] for k in fns}
    for _ in range(repeats):
        if setup is not None:
            setup()
        for k, (fn, per) in fns.items():
            samples[k].append(median_us(fn, max(1, number // per)) / per)
    return {k: float(np.median(v)) for k, v in samples.items()}


def random_state(system, seed=0):
    rng = np.random.default_rng(seed)
    q = system.q0
    v = system.project_velocity(q, [rng.normal(scale=0.5, size=a.nv) for a in system.arms])
    tau = [rng.uniform(-0.3, 0.3, a.nv) * a.effort_limit for a in system.arms]
    return q, v, tau


def bench_gauss(Ns, repeats, number):
    rows = []
    for N in Ns:
        system = panda_ring(N)
        stack = stack_for(system)
        q, v, tau = random_state(system)
        Q, V, T = (np.concatenate(x) for x in (q, v, tau))
        kernel = compiled.kernel_for(system, stack)
        us = medians({"public": (lambda: system.constrained_dynamics(q, v, tau), 1),
                      "stacked": (lambda: stacked_dynamics(system, Q, V, T, "gauss", None, True, None, stack), 1),
                      "kernel": (lambda: kernel.solve(Q, V, T, 0.0, 0.0, False, None), 1),
                      "python_reference": (lambda: gauss_dynamics(system, Q, V, T, None, True, None, stack), 1),
                      "constraintDynamics": (raw_constraint_dynamics(system, q, v, tau), 1)}, repeats, number)
        ratio = us["public"] / us["constraintDynamics"]
        rows.append({"N": N, "us": us, "public/constraintDynamics": ratio,
                     "kernel/constraintDynamics": us["kernel"] / us["constraintDynamics"],
                     "python_reference/public": us["python_reference"] / us["public"],
                     "target": TARGETS[f"gauss_{N}"], "met": ratio <= TARGETS[f"gauss_{N}"]})
        print(f"  N={N}: " + ", ".join(f"{k} {x:.1f} us" for k, x in us.items()), flush=True)
    return rows


def bench_batch(repeats, B=20_000):
    system = panda_ring(2)
    q, v, tau = random_state(system)
    rng = np.random.default_rng(1)
    Q = np.concatenate(q) + 0.01 * rng.normal(size=(B, 14))     # states need not be consistent to be timed
    V, T = np.tile(np.concatenate(v), (B, 1)), np.tile(np.concatenate(tau), (B, 1))
    us = medians({"batch": (lambda: gauss_batch(system, Q, V, T, threads=1), B)}, repeats, B)["batch"]
    return {"N": 2, "B": B, "threads": 1, "us_per_state": us, "states_per_s": 1e6 / us,
            "target": TARGETS["batch_states_per_s"], "met": 1e6 / us >= TARGETS["batch_states_per_s"]}


def mujoco_plant(system, integrator: str, q, v, tau):
    """coop_pin.interop.mujoco's export of ``system`` (default welds, no visuals) at ``(q, v, tau)``:
    (model, data, a function that puts data back to that state)."""
    import mujoco

    from coop_pin.interop.mujoco import MujocoSettings, compile_export, set_state

    export = compile_export(system, MujocoSettings(timestep=DT, integrator=integrator), visuals=False)
    data = mujoco.MjData(export.model)
    set_state(system, export, data, q, v, tau)
    return export.model, data, lambda: set_state(system, export, data, q, v, tau)


def bench_step(repeats, number):
    import mujoco

    system = load_scenario(ROOT / "robots" / "dual_panda_beam.toml")
    q, v, tau = random_state(system)
    euler = Simulator(system, integrator="euler", baumgarte=BAUMGARTE, project=False)
    rk4 = Simulator(system, integrator="rk4", baumgarte=BAUMGARTE, project=True)
    mj = {k: mujoco_plant(system, k, q, v, tau) for k in ("euler", "rk4")}
    us = medians({"euler_step": (lambda: euler.step(q, v, tau, DT), 1),
                  "rk4_projected_step": (lambda: rk4.step(q, v, tau, DT), 1),
                  "mj_step_euler": (lambda: mujoco.mj_step(*mj["euler"][:2]), 1),
                  "mj_step_rk4": (lambda: mujoco.mj_step(*mj["rk4"][:2]), 1)}, repeats, number,
                 setup=lambda: [reset() for _m, _d, reset in mj.values()])
    return {"us": us, "mujoco": mujoco.__version__, "dt": DT, "baumgarte": BAUMGARTE,
            "euler/mj_euler": us["euler_step"] / us["mj_step_euler"],
            "rk4/mj_rk4": us["rk4_projected_step"] / us["mj_step_rk4"]}


def profile(gauss_rows, batch, repeats, number):
    """Where one Gauss call's time goes at N = 2, from this run: the C++ work alone (the batch,
    per state), the binding (bare kernel call minus that: reading the inputs, making the result
    arrays), the Python side (public call minus bare kernel call: input checks, the stack and
    kernel lookup, the record); for scale, the two Pinocchio passes that the kernel's one fused
    recursion replaces (crba WORLD and nonLinearEffects), timed one by one from Python."""
    g = next(row for row in gauss_rows if row["N"] == 2)["us"]
    system = panda_ring(2)
    stack = stack_for(system)
    model, data = stack.model, stack.model.createData()
    q, v, _tau = random_state(system)
    Q, V = np.concatenate(q), np.concatenate(v)
    passes = medians({"crba_world": (lambda: pin.crba(model, data, Q, pin.Convention.WORLD), 1),
                      "nonLinearEffects": (lambda: pin.nonLinearEffects(model, data, Q, V), 1),
                      "python_call_floor": (lambda: pin.SE3.Identity(), 1)}, repeats, number)
    return {"cpp_per_state": batch["us_per_state"], "binding": g["kernel"] - batch["us_per_state"],
            "python_side": g["public"] - g["kernel"], **passes}


def missed(value: float, target: float, below: bool = True) -> str:
    """'met' or 'missed by 1.4x' (value / target for upper bounds, target / value for lower ones)."""
    ok = value <= target if below else value >= target
    return "met" if ok else f"missed by {(value / target if below else target / value):.2f}x"


def markdown(r) -> str:
    lines = ["| N | public gauss (us) | kernel (us) | Python reference (us) | bare constraintDynamics (us) | "
             "public / cD | target | kernel / cD |", "|---|---|---|---|---|---|---|---|"]
    for g in r["gauss"]:
        u = g["us"]
        lines.append(f"| {g['N']} | {u['public']:.1f} | {u['kernel']:.1f} | {u['python_reference']:.1f} | "
                     f"{u['constraintDynamics']:.1f} | {g['public/constraintDynamics']:.2f} | <= {g['target']} "
                     f"({missed(g['public/constraintDynamics'], g['target'])}) | {g['kernel/constraintDynamics']:.2f} |")
    b, s, p = r["batch"], r["step"], r["profile"]
    lines += ["", f"Batched Gauss, N = 2, one thread: {b['states_per_s']:,.0f} states/s ({b['us_per_state']:.2f} us/state; "
              f"target >= {b['target']:,.0f}: {missed(b['states_per_s'], b['target'], below=False)}).", "",
              "| dual-Panda beam, dt = 1 ms | coop_pin (us) | MuJoCo mj_step (us) | ratio | target |", "|---|---|---|---|---|",
              f"| Euler + Baumgarte (no projection) vs Euler | {s['us']['euler_step']:.1f} | {s['us']['mj_step_euler']:.1f} | "
              f"{s['euler/mj_euler']:.2f} | <= 1.0 ({missed(s['euler/mj_euler'], 1.0)}) |",
              f"| RK4 + Baumgarte + projection vs RK4 | {s['us']['rk4_projected_step']:.1f} | {s['us']['mj_step_rk4']:.1f} | "
              f"{s['rk4/mj_rk4']:.2f} | <= 1.0 ({missed(s['rk4/mj_rk4'], 1.0)}) |", "",
              f"Profile of one Gauss call, N = 2 (us): C++ work {p['cpp_per_state']:.2f} (batched, per state), "
              f"binding {p['binding']:.2f} (bare kernel call minus that), Python side {p['python_side']:.2f} "
              f"(public call minus bare kernel call); for scale, the Pinocchio passes the fused recursion replaces, "
              f"from Python: crba WORLD {p['crba_world']:.2f}, nonLinearEffects {p['nonLinearEffects']:.2f}, "
              f"a Python call {p['python_call_floor']:.2f}. Callgrind breakdown: docs/compiled.md.",
              f"Machine: {r['machine']['cpu']}, {r['machine']['cores']} cores, 1-min load average "
              f"{r['machine']['load_average_at_start'][0]:.2f} at start, {r['load_average_at_end'][0]:.2f} at the end."]
    return "\n".join(lines)


def write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (smoke run)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_compiled.json"))
    args = ap.parse_args(argv)
    paths = kernels.status()
    off = {k: paths[k].reason for k in ("gauss", "gauss_batch", "step") if not paths[k].compiled}
    if off:
        print(f"the kernels this benchmark times do not run compiled: {off}", file=sys.stderr)
        return 1
    repeats, number = (3, 200) if args.quick else (9, 2000)
    result = {"machine": machine(), "repeats": repeats, "calls_per_repeat": number, "targets": TARGETS}
    print("gauss vs bare constraintDynamics:", flush=True)
    result["gauss"] = bench_gauss((2, 3, 8), repeats, number)
    result["batch"] = bench_batch(repeats)
    result["step"] = bench_step(repeats, number // 4)
    result["profile"] = profile(result["gauss"], result["batch"], repeats, number)
    result["load_average_at_end"] = list(os.getloadavg())
    write_json_atomic(args.out, result)
    table = markdown(result)
    write_text_atomic(args.out.with_suffix(".md"), table + "\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
