"""A campaign's results in a Zarr store: one chunk per job, written atomically by the job.

Layout of ``STORE.zarr`` (Zarr format 3, a directory)::

    attrs["coop_pin_campaign"]   spec (plain data), coop_pin version, n_jobs, result shapes
    status      (n_jobs,) int8   0 pending, 1 done, 2 failed (the job raised)
    note        (n_jobs,) str    the failed job's error, or why a run failed physically
    seconds     (n_jobs,) f8     the job's own wall time, s (not part of its result)
    params/NAME (n_jobs,) f8     each grid or random parameter of each job
    results/NAME (n_jobs, *shape) f8, chunks (1, *shape), uncompressed, NaN until the job is done

A job writes its result chunks, then ``seconds`` and ``note``, and its ``status`` chunk last:
every chunk is written to a temporary file and renamed (Zarr's ``LocalStore``), so a killed
job leaves either nothing or a complete chunk, and a job counts as done only once all of its
chunks are there. Jobs write disjoint chunks, so any number of workers can share the store
(a shared file system when they run on several machines).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zarr

from coop_pin.model.errors import FileFormatError
from coop_pin.model.version import VERSION

from .spec import CampaignSpec

ATTR = "coop_pin_campaign"
PENDING, DONE, FAILED = 0, 1, 2


def package_version() -> str:
    """The coop_pin version (:data:`coop_pin.model.version.VERSION`) that writes or resumes a store."""
    return VERSION


def create_or_open(path, spec: CampaignSpec, shapes: dict, params: list[dict]) -> zarr.Group:
    """The store at ``path`` for ``spec``: created if absent (or an empty folder), reopened to
    resume if it holds this spec. ``shapes`` gives each result's shape per job, ``params`` each
    job's parameters (one dict per job: their count is the store's ``n_jobs``). A new store is
    built in a temporary folder beside ``path`` and renamed onto it, so a store either has all of
    its arrays and attributes or does not exist.

    Raises
    ------
    FileFormatError
        ``path`` exists but is not a campaign store, or holds another spec or another layout of its
        results (nothing is changed).
    """
    path = Path(path)
    if path.is_dir() and not any(path.iterdir()):
        path.rmdir()
    if path.exists():
        group = open_store(path)
        if group.attrs[ATTR]["spec"] != spec.as_dict():
            raise FileFormatError(path, "a campaign store of another spec",
                                  "the same spec to resume, or a new --out STORE to start another campaign")
        check_version(path, group)
        check_layout(path, group, shapes)
        return group
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=path.name + ".", suffix=".creating"))
    try:
        _build(tmp, spec, shapes, params)
        os.rename(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return open_store(path)


def _build(folder: Path, spec: CampaignSpec, shapes: dict, params: list[dict]) -> None:
    """Every array of a new store of ``spec`` in ``folder``, the attributes last."""
    group = zarr.open_group(str(folder), mode="w")
    n = len(params)
    group.create_array("status", shape=(n,), chunks=(1,), dtype="i1", fill_value=PENDING)
    group.create_array("note", shape=(n,), chunks=(1,), dtype=str, fill_value="")
    group.create_array("seconds", shape=(n,), chunks=(1,), dtype="f8", fill_value=np.nan)
    for name, shape in shapes.items():   # uncompressed: results are scalars per job, or per-sample doubles that
        # Zstd shrinks by ~5 % for ~0.03 us of CPU each (0.37 us a sample of a Lemma 3 sweep, 11 terms)
        group.create_array(f"results/{name}", shape=(n, *shape), chunks=(1, *shape), dtype="f8", fill_value=np.nan,
                           compressors=None)
    for name in (*spec.grid, *spec.random):
        group.create_array(f"params/{name}", shape=(n,), chunks=(max(n, 1),), dtype="f8")[:] = [
            p[name] for p in params]
    group.attrs[ATTR] = {"spec": spec.as_dict(), "version": package_version(), "n_jobs": n,
                         "shapes": {k: list(v) for k, v in shapes.items()}}


def open_store(path, mode: str = "r+") -> zarr.Group:
    """Open an existing campaign store; FileFormatError if ``path`` is not one."""
    try:
        group = zarr.open_group(str(path), mode=mode)
        group.attrs[ATTR]
    except (FileNotFoundError, KeyError, zarr.errors.GroupNotFoundError, ValueError) as e:
        raise FileFormatError(path, f"not a coop_pin campaign store ({type(e).__name__})",
                              "a directory written by `coop-pin campaign run`") from None
    return group


def check_layout(path, group: zarr.Group, shapes: dict) -> None:
    """FileFormatError unless the store's results per job are ``shapes`` (name -> shape), the layout
    this coop_pin writes for its kind: a store of an older layout is neither resumed nor read."""
    stored, expected = group.attrs[ATTR].get("shapes"), {k: list(v) for k, v in shapes.items()}
    if stored != expected:
        raise FileFormatError(path, f"a campaign store whose results per job are {stored}",
                              f"{expected}, the layout this coop_pin writes (run the campaign again into a new store)")


def check_version(path, group: zarr.Group | None = None) -> None:
    """FileFormatError unless the store at ``path`` was made by this coop_pin version (no mixed results)."""
    made_by = (group if group is not None else open_store(path, mode="r")).attrs[ATTR]["version"]
    if made_by != package_version():
        raise FileFormatError(path, f"a store made by coop_pin {made_by}, this is coop_pin {package_version()}",
                              "the same coop_pin version on the client and every worker")


def write_job(path, index: int, results: dict, seconds: float, note: str, status: int) -> None:
    """Write job ``index``'s chunks into the store at ``path``, its status chunk last."""
    group = zarr.open_group(str(path), mode="r+")
    for name, value in results.items():
        group[f"results/{name}"][index] = value
    group["seconds"][index] = seconds
    group["note"][index] = note
    group["status"][index] = status


@dataclass(frozen=True)
class StoreStatus:
    """What a campaign store holds.

    Attributes
    ----------
    name, kind, version : str     the spec's name and kind; the coop_pin that created the store
    n_jobs, done, failed : int
    failures : list of (int, str) the failed jobs and their errors
    """

    name: str
    kind: str
    version: str
    n_jobs: int
    done: int
    failed: int
    failures: list

    @property
    def pending(self) -> int:
        return self.n_jobs - self.done - self.failed


def store_status(path) -> StoreStatus:
    """Count done, failed and pending jobs of the store at ``path``."""
    group = open_store(path, mode="r")
    meta, status = group.attrs[ATTR], group["status"][:]
    failed = np.flatnonzero(status == FAILED)
    notes = group["note"]
    return StoreStatus(meta["spec"]["name"], meta["spec"]["kind"], meta["version"], meta["n_jobs"],
                       int(np.count_nonzero(status == DONE)), len(failed), [(int(i), str(notes[i])) for i in failed])


def read_results(path) -> dict:
    """Every array of the store at ``path``: ``status``, ``note``, ``seconds``, ``params/*``, ``results/*``."""
    return _arrays(open_store(path, mode="r"))


def read_checked(path, result_shapes) -> tuple[CampaignSpec, dict]:
    """The spec of the store at ``path`` and every array of it (:func:`read_results`), after
    :func:`check_layout` against ``result_shapes(spec)`` (its kind's): what a report reads."""
    group = open_store(path, mode="r")
    spec = CampaignSpec.from_dict(group.attrs[ATTR]["spec"])
    check_layout(path, group, result_shapes(spec))
    return spec, _arrays(group)


def _arrays(group: zarr.Group) -> dict:
    out = {name: group[name][:] for name in ("status", "note", "seconds")}
    for sub in ("params", "results"):
        if sub in group:
            out.update({f"{sub}/{k}": a[:] for k, a in group[sub].arrays()})
    return out
