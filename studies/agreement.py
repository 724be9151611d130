"""Agreement of the three closed-chain formulations and drift of the simulation, as reported in README.

Run from the repository root::

    PYTHONPATH=src python studies/agreement.py [--states 200] [--duration 5] [--out studies/results/agreement.json]

1. For every shipped scenario, ``--states`` random consistent states (object within 3 cm /
   3 deg of its initial pose, chain closed by IK, joint velocities projected onto the grasp
   constraints, torques within 30 % of the limits): the largest relative difference of the
   wrenches, joint and object accelerations of KKT and Pinocchio w.r.t. Gauss.
2. ``--duration`` s runs with RK4, dt = 2 ms (torque-driven: per-arm computed-torque PD plus a
   wiggle; the Baxter pair also passively, joint friction 5 N m s/rad): largest joint-angle
   difference between the methods, and the grasp residual without stabilization, with
   Baumgarte (alpha, beta) = (20, 100) and with projection.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from coop_pin import load_scenario  # noqa: E402
from coop_pin.sim.simulator import simulate  # noqa: E402

SCENARIOS = ("dual_panda_beam", "dual_baxter_box", "tri_hetero_plate")
ROBOTS = Path(__file__).resolve().parents[1] / "robots"


def random_states(system, n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        wMo = system.object_pose0 * pin.exp6(np.concatenate([rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.05, 0.05, 3)]))
        q = system.close_chain(q_guess=system.q0, object_pose=wMo)
        v = system.project_velocity(q, [rng.normal(scale=0.5, size=a.nv) for a in system.arms])
        yield q, v, [rng.uniform(-0.3, 0.3, a.nv) * a.effort_limit for a in system.arms]


def rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(b).max())


def state_agreement(system, n) -> dict:
    worst = {m: {"wrenches": 0.0, "ddq": 0.0, "object_acceleration": 0.0} for m in ("kkt", "pinocchio")}
    for q, v, tau in random_states(system, n):
        g = system.constrained_dynamics(q, v, tau, method="gauss")
        for m, w in worst.items():
            o = system.constrained_dynamics(q, v, tau, method=m)
            w["wrenches"] = max(w["wrenches"], rel(o.wrenches, g.wrenches))
            w["ddq"] = max(w["ddq"], rel(np.concatenate(o.ddq), np.concatenate(g.ddq)))
            w["object_acceleration"] = max(w["object_acceleration"], rel(o.object_acceleration, g.object_acceleration))
    return worst


def torque_driven(system):
    def tau(t, q, v):
        return [a.nonlinear_effects(qi, np.zeros(a.nv)) + a.joint_inertia(qi) @ (
                25.0 * (q0 - qi) - 10.0 * vi + 2.0 * np.sin(2 * np.pi * t + np.arange(a.nv)))
                for a, qi, vi, q0 in zip(system.arms, q, v, system.q0)]
    return tau


def passive(t, q, v):
    return [-5.0 * vi for vi in v]


def run_agreement(system, tau, duration, dt=0.002) -> dict:
    v0 = [np.zeros(a.nv) for a in system.arms]
    runs = {m: simulate(system, system.q0, v0, tau, duration, dt, method=m) for m in ("gauss", "kkt", "pinocchio")}
    free = simulate(system, system.q0, v0, tau, duration, dt, method="gauss", project=False)
    baum = simulate(system, system.q0, v0, tau, duration, dt, method="gauss", project=False, baumgarte=(20.0, 100.0))
    return {"max_dq_kkt": float(np.abs(runs["kkt"].q - runs["gauss"].q).max()),
            "max_dq_pinocchio": float(np.abs(runs["pinocchio"].q - runs["gauss"].q).max()),
            "residual_projection": float(max(r.residual.max() for r in runs.values())),
            "residual_none": float(free.residual.max()), "residual_baumgarte": float(baum.residual.max()),
            "velocity_residual_none": float(free.velocity_residual.max())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=200)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--out", type=Path, default=Path("studies/results/agreement.json"))
    args = ap.parse_args(argv)
    out = {"states": args.states, "duration": args.duration, "scenarios": {}}
    for name in SCENARIOS:
        system = load_scenario(ROBOTS / f"{name}.toml")
        entry = {"states": state_agreement(system, args.states), "torque_driven": run_agreement(
            system, torque_driven(system), args.duration)}
        if name == "dual_baxter_box":
            entry["passive"] = run_agreement(system, passive, args.duration)
        out["scenarios"][name] = entry
        print(name, json.dumps(entry, indent=1), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=args.out.parent, prefix=args.out.name + ".", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(out, f, indent=2)
    os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
