"""Benchmark: the Lemma 3 sweep of 10^6 (q, v, payload) samples of one 7-DoF arm on one core.

    PYTHONPATH=src python benchmarks/bench_sweep.py [--samples 1e6] [--robot panda] [--out benchmarks/results/bench_sweep.json]

The sweep of docs/lemma3.md (links 10 %, seed 0, payload 0-3 kg 5 cm beyond the EE frame, the
nominal model as estimate), on one core: the process is pinned to one CPU and OpenBLAS to one
thread (unless OPENBLAS_NUM_THREADS is set: its thread pool made the sweep's small-matrix work
1.5-30x slower on this shared machine).

1. One chunk of 65536 samples side by side (CPU time, medians of 3 interleaved repeats):
   ``UncertainSet.terms`` (the compiled kernel when built), ``UncertainSet.reference_terms`` (the
   Python reference), and the stages of each: the bare kernel call, the kernel without the
   estimate's model (``DiagonalEstimate`` without Gamma_hat: the eigenvalue work and the true
   model only), the kernel's Gamma terms alone (``eigenvalues=False``, what the refinement of
   those terms runs), the binding's call alone in either copy of the kernel's block code (the
   default one, and ``portable=True``: the build's default instruction set where the default
   runs the AVX2 copy; ``avx2`` says which), the reference's
   crba loop, ``rneaInParallel`` and numpy terms. The floor is
   Pinocchio's crba and rnea(q, v, 0) of the estimate alone at the same samples, in C++ on one
   thread (``lemma3_floor``): the two passes a kernel that builds its own estimate cannot do
   without. Target: the bare call within 1.5x the floor.
2. The full sweep as a serial ``lemma3`` campaign into a Zarr store (``run_campaign`` with
   ``workers=0``), then ``sweep_store_bounds`` (merge and local refinement from the 3 worst
   samples of every quantity): CPU time of this process (the verdict: on a shared machine wall
   time also counts the other jobs on the pinned core) and wall time. Target: 10^6
   samples, campaign and refinement together, in <= 5 s of CPU on one core (about 25 s with the
   reference); a run of fewer samples extrapolates it: the campaign scaled to 10^6 samples, the
   refinement (a fixed cost, the same for 10^5 samples as for 10^6) as measured.
3. Where the time goes when the target is missed: the campaign's and the refinement's shares,
   and per chunk the Sobol points, the kernel and the rest of ``chunk_record``.

Results are printed and written atomically as JSON (``--out``); ``benchmarks/tables.py`` makes
the table of docs/performance.md from it.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # must precede the numpy import

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))   # the sibling benchmark's helpers
from bench_dynamics import machine, write_json_atomic  # noqa: E402
from coop_pin import kernels  # noqa: E402
from coop_pin.experiments.campaigns import lemma3_spec, run_campaign, sweep_store_bounds  # noqa: E402
from coop_pin.model.arm import Arm  # noqa: E402
from coop_pin.robust import nominal_estimate  # noqa: E402
from coop_pin.robust.compiled_terms import compiled_terms, estimate_models  # noqa: E402
from coop_pin.robust.model_errors import error_terms  # noqa: E402
from coop_pin.robust.sweep import (  # noqa: E402
    UncertainSet,
    chunk_record,  # noqa: E402
    sobol_points,
)
from coop_pin.robust.uncertain_models import (  # noqa: E402
    DiagonalEstimate,  # noqa: E402
    batch_inertia,
    batch_nonlinear,
)

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 5.0          # 10^6 samples on one core
FLOOR_TARGET = 1.5      # the kernel's per-sample cost / the estimate's crba + rnea
CHUNK = 2**16           # the campaign's default chunk
PAYLOAD, COM, LINK_ERROR = (0.0, 3.0), (0.0, 0.0, 0.05), 0.1


def pin_to_one_core() -> int | None:
    """Pin this process to the first CPU it may use; its number, or None where that is not possible."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


def medians_us_per_sample(fns: dict, samples: int, repeats: int = 3) -> dict:
    """Median CPU time per sample (us) of each function, repeats interleaved so load changes hit all alike."""
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.process_time()
            fn()
            times[k].append(time.process_time() - t0)
    return {k: 1e6 * float(np.median(v)) / samples for k, v in times.items()}


def chunk_side_by_side(uset: UncertainSet, B: int) -> dict:
    arm, est = uset.nominal, nominal_estimate(uset.nominal)
    x = sobol_points(uset.dim, 0, B, 0)
    q, v, m = uset.states(x)
    t = uset.payload_fraction(m)
    L, G = uset.true_model(q, v, m)
    Lh, Gh = est.inertia(q), est.nonlinear(q, v)
    qc, vc, tc = (np.ascontiguousarray(a, dtype=float) for a in (q, v, t))
    models = (uset.ends[0].model, uset.ends[1].model, *estimate_models(est))   # true_lo, true_hi, estimate, c, gamma
    fns = {"reference": lambda: uset.reference_terms(est, x),
           "reference: crba loop (2 true models + estimate)": lambda: [batch_inertia(a, q) for a in (*uset.ends, arm)],
           "reference: rneaInParallel, 1 thread (3 models)": lambda: [batch_nonlinear(a, q, v, 1)
                                                                    for a in (*uset.ends, arm)],
           "reference: numpy terms (eigvalsh, solve, svd)": lambda: error_terms(L, G, Lh, Gh),
           "sobol points": lambda: sobol_points(uset.dim, 0, B, 0)}
    if kernels.compiled("lemma3"):
        fns |= {"kernel": lambda: uset.terms(est, x),
                "kernel: bare call": lambda: compiled_terms(uset.ends[0], uset.ends[1], t, est, q, v, num_threads=1),
                "kernel: bare call, no estimate model": lambda: compiled_terms(
                    uset.ends[0], uset.ends[1], t, DiagonalEstimate(1.0), q, v, num_threads=1),
                "kernel: bare call, Gamma terms alone": lambda: compiled_terms(
                    uset.ends[0], uset.ends[1], t, est, q, v, num_threads=1, eigenvalues=False),
                "kernel: binding call": lambda: kernels.EXTENSION.lemma3_terms(*models, qc, vc, tc, 1, True, False),
                "kernel: binding call, baseline instruction set (portable=True)": lambda: kernels.EXTENSION.lemma3_terms(
                    *models, qc, vc, tc, 1, True, True),
                "floor: crba + rnea of the estimate (lemma3_floor)": lambda: kernels.EXTENSION.lemma3_floor(
                    arm.model, qc, vc)}
    us = medians_us_per_sample(fns, B)
    out = {"samples": B, "us_per_sample": us}
    if kernels.compiled("lemma3"):
        out["avx2"] = kernels.EXTENSION.lemma3_avx2()
        out["reference/kernel"] = us["reference"] / us["kernel"]
        floor = us["floor: crba + rnea of the estimate (lemma3_floor)"]
        out["floor_us"], out["kernel/floor"] = floor, us["kernel: bare call"] / floor
        out["kernel_samples_per_s"] = 1e6 / us["kernel: bare call"]
        out["floor_target"], out["floor_met"] = FLOOR_TARGET, out["kernel/floor"] <= FLOOR_TARGET
    return out


def full_sweep(robot: str, n: int) -> dict:
    spec = lemma3_spec(robot, PAYLOAD, COM, LINK_ERROR, n, seed=0, chunk=CHUNK)
    with tempfile.TemporaryDirectory() as out:
        store = os.path.join(out, "sweep.zarr")
        w0, c0 = time.perf_counter(), time.process_time()
        run_campaign(spec, store, workers=0, progress=False)
        w1, c1 = time.perf_counter(), time.process_time()
        b = sweep_store_bounds(store, n_starts=3)
        w2, c2 = time.perf_counter(), time.process_time()
    # 10^6 samples: measured at n = 10^6; else the campaign scaled to 10^6 samples plus the refinement as it
    # is (it does not grow with the samples: scaling it too would overstate a small run's 10^6 figure)
    return {"samples": n, "wall_s": w2 - w0, "cpu_s": c2 - c0, "campaign_wall_s": w1 - w0, "campaign_cpu_s": c1 - c0,
            "refine_wall_s": w2 - w1, "refine_cpu_s": c2 - c1, "cpu_1e6_s": (c1 - c0) * 1e6 / n + (c2 - c1),
            "cpu_1e6_measured": n == 10**6,
            "samples_per_cpu_s": n / (c2 - c0),
            "summary": {"alpha_sampled": b.alpha.sampled, "alpha_refined": b.alpha.refined,
                        "phi_sampled": b.phi.sampled, "phi_refined": b.phi.refined,
                        "B_M_refined": b.B_M.refined, "B_m": b.B_m, "fail_fraction": b.failures.fraction}}


def chunk_profile(uset: UncertainSet) -> dict:
    """CPU time of one campaign chunk's chunk_record and of its Sobol points and kernel call, s."""
    est = nominal_estimate(uset.nominal)
    us = medians_us_per_sample({"chunk_record": lambda: chunk_record(uset, est, 0, CHUNK, 0)}, CHUNK)
    return {"chunk_record_us_per_sample": us["chunk_record"]}


def report(res: dict) -> None:
    print(f"machine: {res['machine']['cpu']}, pinned to CPU {res['pinned_cpu']}, load average at start "
          f"{res['machine']['load_average_at_start'][0]:.2f}; kernel built: {res['compiled']}")
    c = res["chunk"]
    print(f"one chunk of {c['samples']} samples, CPU us per sample (median of 3):")
    for k, v in c["us_per_sample"].items():
        print(f"  {k:46s} {v:7.2f}")
    if "reference/kernel" in c:
        print(f"  reference / kernel: {c['reference/kernel']:.2f}x")
        verdict = "met" if c["floor_met"] else "MISSED"
        print(f"  kernel {c['kernel_samples_per_s']:.3g} samples/s on one core; floor (Pinocchio's crba + rnea of the "
              f"estimate alone) {c['floor_us']:.2f} us; bare call / floor {c['kernel/floor']:.2f}x, "
              f"target {FLOOR_TARGET:g}x -> {verdict}")
    s = res["sweep"]
    verdict = "met" if s["met"] else f"MISSED by {s['cpu_1e6_s'] / TARGET_S:.2f}x"
    how = "measured" if s["cpu_1e6_measured"] else "extrapolated: the campaign scaled, the refinement as it is"
    print(f"lemma3 campaign (serial) {res['robot']}, {s['samples']} samples: {s['cpu_s']:.2f} s CPU "
          f"({s['wall_s']:.2f} s wall): campaign {s['campaign_cpu_s']:.2f} s, merge + refinement "
          f"{s['refine_cpu_s']:.2f} s; {s['samples_per_cpu_s']:.3g} samples per CPU s; 10^6 samples: "
          f"{s['cpu_1e6_s']:.2f} s CPU ({how}), target {TARGET_S:g} s -> {verdict}")
    print(f"  chunk_record {res['profile']['chunk_record_us_per_sample']:.2f} us per sample "
          f"(Sobol points {c['us_per_sample']['sobol points']:.2f}); summary {s['summary']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=float, default=1e6)
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "bench_sweep.json")
    args = ap.parse_args()
    cpu = pin_to_one_core()
    uset = UncertainSet(Arm.from_robot(args.robot), PAYLOAD, COM, LINK_ERROR, seed=0)
    res = {"machine": machine(), "pinned_cpu": cpu, "robot": args.robot, "compiled": kernels.compiled("lemma3"),
           "settings": {"payload": PAYLOAD, "payload_com": COM, "link_error": LINK_ERROR, "estimate": "nominal",
                        "chunk": CHUNK, "n_starts": 3},
           "chunk": chunk_side_by_side(uset, CHUNK), "profile": chunk_profile(uset)}
    sweep = full_sweep(args.robot, int(args.samples))
    sweep["target_1e6_s"], sweep["met"] = TARGET_S, sweep["cpu_1e6_s"] <= TARGET_S
    res["sweep"] = sweep
    report(res)
    write_json_atomic(args.out, res)


if __name__ == "__main__":
    main()
