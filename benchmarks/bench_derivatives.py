"""Values and exact derivatives of the Gauss dynamics against Pinocchio's constrained-dynamics derivatives.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_derivatives.py [--quick] [--out benchmarks/results/bench_derivatives.json]

Side by side in one run, on the dual-Panda beam (robots/dual_panda_beam.toml) and N = 3, 8
Pandas on a ring (bench_dynamics.panda_ring), at one consistent state:

- ``system.dynamics_derivatives(q, v, tau)``: the public call, values and the nine partials;
- the bare kernel call ``GaussKernel.derivatives`` (where the extension is built) and the Python
  reference (``with coop_pin.reference("derivatives")``);
- ``system.constrained_dynamics(q, v, tau)``: the values alone (the compiled Gauss call where built);
- ``pin.constraintDynamics`` and ``pin.computeConstraintDynamicsDerivatives`` on the same chain
  (arms + free-flyer object, one LOCAL CONTACT_6D constraint per grasp), called from Python,
  alone and as the pair. Target: public derivatives / pair <= 0.5.

CPU time of this process (``time.process_time``), medians of interleaved repeats; ratios are of
medians. Written atomically as JSON with the machine.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))   # the sibling benchmarks' chains and helpers
import coop_pin  # noqa: E402
from bench_compiled import medians, random_state  # noqa: E402
from bench_dynamics import machine, panda_ring, write_json_atomic  # noqa: E402
from coop_pin import kernels  # noqa: E402
from coop_pin.dynamics import compiled, load_scenario, stack_for  # noqa: E402
from coop_pin.dynamics.pinocchio_ref import chain_for  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TARGET = 0.5           # public derivatives call / (constraintDynamics + its derivatives), from Python


def pinocchio_calls(system, q, v, tau):
    """``constraintDynamics`` alone and followed by ``computeConstraintDynamicsDerivatives``, on the
    pinocchio method's chain at the same state (object pose and twist from arm 1)."""
    ch = chain_for(system)
    n, f1 = ch.n, ch.ee_frames[0]
    qc, vc, tc = np.zeros(ch.model.nq), np.zeros(ch.model.nv), np.zeros(ch.model.nv)
    qc[:n], vc[:n], tc[:n] = np.concatenate(q), np.concatenate(v), np.concatenate(tau)
    pin.forwardKinematics(ch.model, ch.data, qc, vc)
    qc[n:] = pin.SE3ToXYZQUAT(system.object_pose(q))
    vc[n:] = ch.grasp0.act(pin.getFrameVelocity(ch.model, ch.data, f1, pin.ReferenceFrame.LOCAL)).vector
    args = (ch.model, ch.data, qc, vc, tc, ch.cmodels, ch.cdatas, ch.settings)

    def dynamics():
        pin.constraintDynamics(*args)

    def pair():
        pin.constraintDynamics(*args)
        pin.computeConstraintDynamicsDerivatives(ch.model, ch.data, ch.cmodels, ch.cdatas, ch.settings)

    return dynamics, pair


def bench(name, system, repeats, number):
    q, v, tau = random_state(system)
    dynamics, pair = pinocchio_calls(system, q, v, tau)
    fns = {"derivatives": (lambda: system.dynamics_derivatives(q, v, tau), 1),
           "python_reference": (lambda: reference_derivatives(system, q, v, tau), 1),
           "gauss": (lambda: system.constrained_dynamics(q, v, tau), 1),
           "constraintDynamics": (dynamics, 1),
           "constraintDynamics+derivatives": (pair, 1)}
    if kernels.compiled("derivatives"):
        kernel = compiled.kernel_for(system, stack_for(system))
        Q, V, T = (np.concatenate(x) for x in (q, v, tau))
        fns["kernel"] = (lambda: kernel.derivatives(Q, V, T, 0.0, 0.0, False, None), 1)
    us = medians(fns, repeats, number)
    ratio = us["derivatives"] / us["constraintDynamics+derivatives"]
    print(f"  {name}: " + ", ".join(f"{k} {x:.1f} us" for k, x in us.items()) + f"; ratio {ratio:.2f}", flush=True)
    row = {"system": name, "N": system.N, "nv": sum(a.nv for a in system.arms), "us": us,
           "derivatives/pair": ratio, "target": TARGET, "met": ratio <= TARGET}
    if "kernel" in us:
        row["kernel/pair"] = us["kernel"] / us["constraintDynamics+derivatives"]
    return row


def reference_derivatives(system, q, v, tau):
    with coop_pin.reference("derivatives"):
        return system.dynamics_derivatives(q, v, tau)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few repeats (a smoke run, not for the docs)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "bench_derivatives.json")
    args = parser.parse_args(argv)
    repeats, number = (3, 5) if args.quick else (15, 40)
    print(f"kernels: {dict((k, p.compiled) for k, p in kernels.status().items())}", flush=True)
    systems = [("dual_panda_beam", load_scenario("dual_panda_beam")), ("panda_ring_3", panda_ring(3)),
               ("panda_ring_8", panda_ring(8))]
    rows = [bench(name, system, repeats, number) for name, system in systems]
    write_json_atomic(args.out, {"machine": machine(), "repeats": repeats, "number": number,
                                 "derivatives_compiled": kernels.compiled("derivatives"), "rows": rows})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
