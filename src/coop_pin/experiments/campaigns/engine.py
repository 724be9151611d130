"""Run a campaign's pending jobs: in this process, on an embedded Dask ``LocalCluster``, or on a
Dask scheduler at ``tcp://HOST:PORT``.

The client sends each worker the job's parameters (plain data) and the store's path; the
worker rebuilds the system (the kind's module, :mod:`.kinds`), runs the job and writes its chunks into the store
(:func:`.store.write_job`). A job that raises is recorded as failed with its error and the
others go on. Jobs already done (or failed, unless ``retry_failed``) are skipped, so running
a campaign again resumes it. If a worker dies, Dask runs its jobs again elsewhere; a job's
result depends only on the spec and its index, so a rerun writes the same bits.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coop_pin.model.errors import InputError
from coop_pin.model.progress import progress_bar

from .kinds import job_params, n_jobs, result_shapes, run_job
from .spec import CampaignSpec
from .store import DONE, FAILED, check_version, create_or_open, write_job


@dataclass(frozen=True)
class CampaignRun:
    """What one call of :func:`run_campaign` did.

    Attributes
    ----------
    store : Path
    computed : list of int   the jobs this call ran (done or failed now)
    skipped : int            jobs already complete when it started
    failed : list of int     jobs of this call that raised
    seconds : float          wall time of the call, s
    """

    store: Path
    computed: list
    skipped: int
    failed: list
    seconds: float


def execute(kind: str, params: dict, store: str, index: int) -> tuple[int, int]:
    """Run job ``index`` and write it into ``store``; returns ``(index, status)``.

    The job's own errors do not propagate: they are recorded as its ``note`` with status FAILED.
    """
    t0 = time.perf_counter()
    try:
        check_version(store)
        results, note = run_job(kind, params)
        status = DONE
    except Exception as e:  # recorded in the store; the campaign goes on
        results, status = {}, FAILED
        note = f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=-3)}"
    write_job(store, index, results, time.perf_counter() - t0, note, status)
    return index, status


def run_campaign(spec: CampaignSpec, store, workers: int | None = None, scheduler: str | None = None,
                 retry_failed: bool = False, progress: bool | None = None) -> CampaignRun:
    """Run the pending jobs of ``spec`` into the Zarr store ``store`` (created or resumed).

    Parameters
    ----------
    workers : int, optional
        0: in this process, one job after the other. ``N >= 1``: an embedded ``LocalCluster``
        of N worker processes (one thread each) on 127.0.0.1. None: one per core. Ignored
        with ``scheduler``.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:PORT``); its workers must import
        coop_pin and reach ``store`` and the spec's files at the same paths.
    retry_failed : bool
        Run jobs recorded as failed again.
    progress : bool, optional
        Draw a bar (:func:`coop_pin.model.progress.progress_bar`); None: only when stderr is a terminal.
    """
    if workers is not None and (not isinstance(workers, int) or workers < 0):
        raise InputError("workers", workers, "an integer >= 0 (0: in this process)")
    if scheduler is not None and not re.fullmatch(r"[a-z]+://[^/\s]+:\d+", str(scheduler)):
        raise InputError("scheduler", scheduler, "a Dask scheduler address PROTOCOL://HOST:PORT, e.g. tcp://10.0.0.5:8786")
    t0, store = time.perf_counter(), Path(store).resolve()
    params = [job_params(spec, i) for i in range(n_jobs(spec))]
    group = create_or_open(store, spec, result_shapes(spec), params)
    status = group["status"][:]
    complete = (status == DONE) | ((status == FAILED) & (not retry_failed))
    pending = [int(i) for i in np.flatnonzero(~complete)]
    bar = progress_bar(len(status), spec.name, "job", progress, initial=int(complete.sum()))
    with bar:
        outcome = _serial(spec, store, pending, params, bar) if workers == 0 and scheduler is None else \
            _distributed(spec, store, pending, params, bar, workers, scheduler)
    return CampaignRun(store, pending, int(complete.sum()), [i for i, s in outcome if s == FAILED],
                       time.perf_counter() - t0)


def _serial(spec: CampaignSpec, store: Path, pending: list, params: list, bar) -> list:
    out = []
    for i in pending:
        out.append(execute(spec.kind, params[i], str(store), i))
        bar.update()
    return out


def _distributed(spec: CampaignSpec, store: Path, pending: list, params: list, bar, workers, scheduler) -> list:
    from distributed import as_completed

    tag = hashlib.sha256(json.dumps([spec.as_dict(), str(store)], sort_keys=True).encode()).hexdigest()[:12]
    with _client(workers, scheduler) as client:
        futures = [client.submit(execute, spec.kind, params[i], str(store), i, pure=False,
                                 key=f"coop-pin-job-{tag}-{i}") for i in pending]
        out = []
        for future in as_completed(futures):
            out.append(future.result())
            bar.update()
    return out


@contextmanager
def _client(workers, scheduler):
    """A Dask client of the scheduler at ``scheduler``, or of an embedded LocalCluster (closed after)."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler)                 # waits distributed.comm.timeouts.connect (30 s)
        except OSError as e:
            raise InputError("scheduler", scheduler, f"a running Dask scheduler ({e})") from None
        with client:
            yield client
        return
    with LocalCluster(n_workers=workers or os.cpu_count(), threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False}) as cluster, \
            Client(cluster) as client:                 # every socket on loopback; health routes only over HTTP
        yield client
