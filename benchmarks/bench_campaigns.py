"""Scaling of campaigns: jobs/s on 1 and 2 local Dask workers, overhead per job, and a paper
estimate of a 10^8-sample Lemma 3 campaign on a 100-core cluster.

Run from the repository root::

    PYTHONPATH=src python benchmarks/bench_campaigns.py [--jobs 24] [--chunk 8192] [--out FILE]

One process, side by side, on one ``lemma3`` spec (panda, payload 0-3 kg, link error 0.1)
of ``--jobs`` chunks of ``--chunk`` Sobol samples, each configuration into a fresh store:

1. serial (``workers=0``, in this process);
2. a ``LocalCluster`` of 1 worker process, then of 2, each started before the clock (the
   start-up time is reported apart) and warmed by one job.

Per configuration: wall time, jobs/s, the jobs' own summed time (``seconds`` in the store),
and the overhead per job ``(wall * workers - sum of job times) / jobs`` (scheduling, transfer,
opening the store, writing the chunks). The estimate scales the measured per-sample cost to
1526 chunks of 65536 samples on 100 workers. The 1-minute load average is recorded: on a shared
2-core machine the 2-worker ratio is bounded by the cores other users leave free.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from coop_pin.experiments.campaigns import lemma3_spec, read_results, run_campaign  # noqa: E402
from coop_pin.model.files import atomic_write  # noqa: E402

BIG_SAMPLES, BIG_CHUNK, BIG_CORES = 10**8, 65536, 100


def measure(spec, folder: Path, label: str, workers: int) -> dict:
    """Run ``spec`` into a fresh store: serially (workers 0) or on a started LocalCluster."""
    store = folder / f"{label}.zarr"
    if workers == 0:
        t0 = time.perf_counter()
        run_campaign(spec, store, workers=0, progress=False)
        wall, startup = time.perf_counter() - t0, 0.0
    else:
        from distributed import Client, LocalCluster
        t0 = time.perf_counter()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False}) as cluster:
            with Client(cluster) as client:
                warm = lemma3_spec("panda", (0.0, 3.0), (0.0, 0.0, 0.05), 0.1, 64, chunk=64, name="warm")
                client.run(lambda: __import__("coop_pin.experiments.campaigns.kinds") and None)
                run_campaign(warm, folder / f"{label}-warm.zarr", scheduler=cluster.scheduler_address,
                             progress=False)
                startup = time.perf_counter() - t0
                t0 = time.perf_counter()
                run_campaign(spec, store, scheduler=cluster.scheduler_address, progress=False)
                wall = time.perf_counter() - t0
    job_s = read_results(store)["seconds"]
    n, w = len(job_s), max(workers, 1)
    return {"workers": workers, "wall_s": wall, "startup_s": startup, "jobs_per_s": n / wall,
            "job_median_s": float(np.median(job_s)), "job_sum_s": float(job_s.sum()),
            "overhead_per_job_s": (wall * w - float(job_s.sum())) / n}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--jobs", type=int, default=24)
    ap.add_argument("--chunk", type=int, default=8192)
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args()
    machine = (f"{platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start, "
               f"python {platform.python_version()}")
    print(f"machine: {machine}")
    spec = lemma3_spec("panda", (0.0, 3.0), (0.0, 0.0, 0.05), 0.1, args.jobs * args.chunk, chunk=args.chunk)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, workers in (("serial", 0), ("local-1", 1), ("local-2", 2)):
            rows[label] = r = measure(spec, Path(tmp), label, workers)
            print(f"  {label:8s} {r['wall_s']:7.2f} s wall ({r['startup_s']:.1f} s start-up apart), "
                  f"{r['jobs_per_s']:6.2f} jobs/s, job median {r['job_median_s']:.3f} s, "
                  f"overhead {1e3 * r['overhead_per_job_s']:7.1f} ms/job")
    ratio = rows["local-2"]["jobs_per_s"] / rows["local-1"]["jobs_per_s"]
    per_sample = rows["serial"]["job_median_s"] / args.chunk
    n_big = math.ceil(BIG_SAMPLES / BIG_CHUNK)
    big_job = per_sample * BIG_CHUNK + max(rows["local-2"]["overhead_per_job_s"], 0.0)
    big_wall = math.ceil(n_big / BIG_CORES) * big_job
    print(f"  2 workers / 1 worker: {ratio:.2f}x jobs/s; overhead/job time (2 workers): "
          f"{rows['local-2']['overhead_per_job_s'] / rows['local-2']['job_median_s']:.1%}")
    print(f"  paper estimate: 10^8 samples = {n_big} chunks of {BIG_CHUNK} at {1e6 * per_sample:.1f} us/sample "
          f"-> {big_job:.1f} s/job; on {BIG_CORES} cores {math.ceil(n_big / BIG_CORES)} rounds = {big_wall:.0f} s "
          f"(+ refinement, + start-up), against {n_big * big_job / 3600:.1f} h on one core")
    if args.out:
        result = {"machine": machine, "load_average_end": os.getloadavg()[0], "jobs": args.jobs, "chunk": args.chunk,
                  "configurations": rows, "ratio_2_over_1": ratio, "per_sample_us": 1e6 * per_sample,
                  "estimate_1e8_on_100_cores_s": big_wall, "estimate_1e8_one_core_h": n_big * big_job / 3600}
        atomic_write(args.out, lambda f: f.write(json.dumps(result, indent=1).encode()), shared=True)


if __name__ == "__main__":
    main()
