"""Does a multi-threaded OpenBLAS slow coop_pin's small linear algebra down? One BLAS thread vs the default.

    PYTHONPATH=src python benchmarks/bench_openblas.py [--repeats 9] [--out benchmarks/results/openblas.json]

OpenBLAS reads ``OPENBLAS_NUM_THREADS`` once, when numpy loads, so each setting runs in its own
worker process (this script with ``--worker``); the workers alternate, ``--repeats`` times each,
and every case is the median over those repeats of the per-call time (``time.perf_counter``,
batches of calls). Cases: numpy on the block sizes of the toolkit (7 x 7 and 6 x 6 solves and
products, a batched (N, 6, 6) Cholesky solve), one larger dense solve (the KKT system of 8 arms,
110 x 110) and one whole ``constrained_dynamics`` call (gauss, two Pandas). Writes the medians,
the ratio default / one thread per case, the machine and the load average before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "openblas.json"
SETTINGS = {"1 thread": "1", "default": None}   # None: OPENBLAS_NUM_THREADS unset (OpenBLAS uses every core)


def cases():
    """name -> zero-argument callable; built in the worker, after numpy has loaded under its setting."""
    import numpy as np

    from coop_pin import load_scenario

    rng = np.random.default_rng(0)
    A7 = rng.standard_normal((7, 7)) + 7 * np.eye(7)
    b7 = rng.standard_normal(7)
    S6 = np.tile(np.eye(6) * 3, (8, 1, 1)) + 0.1 * rng.standard_normal((8, 6, 6))
    S6 = S6 @ S6.transpose(0, 2, 1)
    r6 = rng.standard_normal((8, 6, 1))
    K = rng.standard_normal((110, 110)) + 110 * np.eye(110)
    k = rng.standard_normal(110)
    system = load_scenario(ROOT / "robots" / "dual_panda_beam.toml")
    q, v = system.q0, [np.zeros(arm.nv) for arm in system.arms]
    tau = [arm.nonlinear_effects(qi, vi) for arm, qi, vi in zip(system.arms, q, v)]
    return {
        "solve 7x7": lambda: np.linalg.solve(A7, b7),
        "matmul 7x7": lambda: A7 @ A7,
        "inv 6x6 x 8 (batched)": lambda: np.linalg.inv(S6),
        "cholesky solve 6x6 x 8 (batched)": lambda: np.linalg.solve(np.linalg.cholesky(S6), r6),
        "solve 110x110": lambda: np.linalg.solve(K, k),
        "constrained_dynamics gauss, 2 Pandas": lambda: system.constrained_dynamics(q, v, tau, method="gauss"),
    }


def per_call_us(f, budget_s: float = 0.2) -> float:
    """Microseconds per call of ``f``, timed over as many calls as fit in about ``budget_s``."""
    f()
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < budget_s:
        for _ in range(20):
            f()
        n += 20
    return (time.perf_counter() - start) / n * 1e6


def worker() -> None:
    import numpy as np

    print(json.dumps({"numpy": np.__version__, "us": {name: per_call_us(f) for name, f in cases().items()}}))


def run_worker(threads: str | None) -> dict:
    env = dict(os.environ)
    env.pop("OPENBLAS_NUM_THREADS", None)
    if threads is not None:
        env["OPENBLAS_NUM_THREADS"] = threads
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT / "src"), env.get("PYTHONPATH")]))
    out = subprocess.run([sys.executable, __file__, "--worker"], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def summarize(samples: dict) -> dict:
    import numpy as np

    names = list(samples["1 thread"][0]["us"])
    med = {s: {n: float(np.median([r["us"][n] for r in runs])) for n in names} for s, runs in samples.items()}
    return {n: {"one_thread_us": med["1 thread"][n], "default_us": med["default"][n],
                "default_over_one_thread": med["default"][n] / med["1 thread"][n]} for n in names}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="worker runs per setting, alternating (default 9)")
    parser.add_argument("--out", type=Path, default=OUT, help="results JSON (default benchmarks/results/openblas.json)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker()
        return 0
    load_before = os.getloadavg()
    samples = {s: [] for s in SETTINGS}
    for _ in range(args.repeats):
        for s, threads in SETTINGS.items():
            samples[s].append(run_worker(threads))
    result = {"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                          "python": platform.python_version(), "numpy": samples["1 thread"][0]["numpy"]},
              "repeats": args.repeats, "load_average_before": load_before, "load_average_after": os.getloadavg(),
              "cases": summarize(samples)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, args.out)
    for name, c in result["cases"].items():
        print(f"{name:40s} 1 thread {c['one_thread_us']:9.2f} us   default {c['default_us']:9.2f} us   "
              f"ratio {c['default_over_one_thread']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
