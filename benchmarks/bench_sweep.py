"""Benchmark: the Lemma 3 sweep of 1,000,000 (q, v, payload) samples for one 7-DoF arm.

    PYTHONPATH=src python benchmarks/bench_sweep.py [--samples 1e6] [--robot panda]

Prints, side by side on one chunk, the per-sample cost of each stage (median of 3) and the
alternatives tried for Gamma (a Python loop of pin.rnea, rneaInParallel on 1 and 2 threads),
then times the full sweep as a serial lemma3 campaign into a Zarr store (run_campaign with
workers=0, then sweep_store_bounds) including the final local refinement.
Target (issue 6): 1e6 samples in <= 60 s on the 2-core container.

OpenBLAS is limited to one thread unless OPENBLAS_NUM_THREADS is already set: on this shared
2-core machine its thread pool made the small-matrix work of the sweep 1.5-30x slower.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # must precede the numpy import

import argparse  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from coop_pin.experiments.campaigns import run_campaign  # noqa: E402
from coop_pin.experiments.campaigns.lemma3 import lemma3_spec, sweep_store_bounds  # noqa: E402
from coop_pin.model.arm import Arm  # noqa: E402
from coop_pin.robust import nominal_estimate  # noqa: E402
from coop_pin.robust.batch import batch_inertia, batch_nonlinear  # noqa: E402
from coop_pin.robust.bounds import UncertainSet, sobol_points  # noqa: E402
from coop_pin.robust.terms import error_terms  # noqa: E402


def median_time(fn, repeat=3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def stages(uset: UncertainSet, B: int) -> None:
    arm = uset.ends[0]
    x = sobol_points(uset.dim, 0, B, 0)
    q, v, m = uset.states(x)
    L, G = uset.true_model(q, v, m)
    est = nominal_estimate(uset.nominal)
    Lh, Gh = est.inertia(q), est.nonlinear(q, v)
    z = np.zeros(arm.nv)

    def rnea_loop():
        for qi, vi in zip(q, v):
            pin.rnea(arm.model, arm.data, qi, vi, z)

    rows = [("crba loop (+ symmetrize), 1 model", lambda: batch_inertia(arm, q)),
            ("Gamma: python loop of pin.rnea", rnea_loop),
            ("Gamma: rneaInParallel, 1 thread", lambda: batch_nonlinear(arm, q, v, num_threads=1)),
            ("Gamma: rneaInParallel, 2 threads", lambda: batch_nonlinear(arm, q, v, num_threads=2)),
            ("numpy: eigvalsh + solve + svd stacks", lambda: error_terms(L, G, Lh, Gh)),
            ("whole chunk: UncertainSet.terms", lambda: uset.terms(est, x))]
    print(f"per-sample cost on one chunk of {B} samples (median of 3):")
    for label, fn in rows:
        print(f"  {label:40s} {1e6 * median_time(fn) / B:7.2f} us")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=float, default=1e6)
    ap.add_argument("--robot", default="panda")
    args = ap.parse_args()
    n = int(args.samples)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; "
          f"pinocchio {pin.__version__}, numpy {np.__version__}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    uset = UncertainSet(Arm.from_robot(args.robot), (0.0, 3.0), (0.0, 0.0, 0.05), 0.1, seed=0)
    stages(uset, 2**16)
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        spec = lemma3_spec(args.robot, (0.0, 3.0), (0.0, 0.0, 0.05), 0.1, n, seed=0)
        run_campaign(spec, os.path.join(out, "sweep.zarr"), workers=0, progress=False)
        b = sweep_store_bounds(os.path.join(out, "sweep.zarr"), n_starts=3)
        wall = time.perf_counter() - t0
    print(f"lemma3 campaign (serial) {args.robot}, {n} samples (chunks of 65536, refinement from 3 worst samples x 5 "
          f"quantities): {wall:.1f} s wall, {1e6 * wall / n:.1f} us/sample; target 60 s for 1e6 -> "
          f"{'met' if wall * 1e6 / n <= 60 else 'MISSED'} (extrapolated linearly if n != 1e6: {wall * 1e6 / n:.1f} s)")
    print(f"  sup alpha {b.alpha.refined:.4g} (sampled {b.alpha.sampled:.4g}), sup Phi {b.phi.refined:.4g} "
          f"(sampled {b.phi.sampled:.4g}), fails (3.75) at {100 * b.failures.fraction:.1f}% of samples")


if __name__ == "__main__":
    main()
