"""Chunked, resumable, atomic on-disk sweep of Lemma 3's terms (millions of samples).

``run_sweep`` evaluates the Sobol points of :mod:`.bounds` chunk by chunk and writes each
chunk as ``chunk_NNNNNN.npz`` (temporary file + ``os.replace``, so a chunk on disk is always
complete). An interrupted sweep started again with the same configuration skips the chunks
already on disk; a different configuration in the same directory is refused. At the end the
worst samples of all chunks are refined (:func:`.bounds.bounds_from_extremes`) and
``summary.json`` is written atomically. A progress bar (tqdm) is drawn only when stderr is a
terminal, unless asked (``progress``); a resumed sweep says how many chunks it found.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from coop_pin.model.errors import FileFormatError
from coop_pin.model.files import atomic_write
from coop_pin.model.progress import progress_bar
from coop_pin.robust.bounds import QUANTITIES, Extremes, LemmaBounds, UncertainSet, bounds_from_extremes, sobol_points
from coop_pin.robust.uncertainty import as_estimate

MANIFEST, SUMMARY = "sweep.json", "summary.json"


def sweep_config(uset: UncertainSet, estimate, n_samples: int, seed: int, chunk: int) -> dict:
    """Everything that determines a sweep's result, as stored in ``sweep.json``."""
    est = as_estimate(estimate)
    return {"robot": uset.nominal.name, "payload_range": list(uset.payload_range),
            "payload_com": [float(c) for c in uset.payload_com], "link_error": float(uset.link_error),
            "link_seed": int(uset.seed), "velocity_fraction": float(uset.velocity_fraction),
            "estimate": est.name, "estimate_c": float(getattr(est, "c", 0.0)), "n_samples": int(n_samples),
            "sobol_seed": int(seed), "chunk": int(chunk), "dim": uset.dim,
            "quantities": list(QUANTITIES)}  # the arrays a chunk file holds: older sweeps are refused


def _check_manifest(out: Path, config: dict) -> None:
    path = out / MANIFEST
    if path.exists():
        old = json.loads(path.read_text())
        for key, value in config.items():
            if old.get(key) != value:
                raise FileFormatError(path, f"a sweep with another configuration ({key}: {old.get(key)!r} on disk, "
                                      f"{value!r} now)", "this run's configuration: use another --out directory "
                                      "or delete it")
    else:
        atomic_write(path, lambda f: f.write(json.dumps(config, indent=1).encode()))


def _chunk_path(out: Path, index: int) -> Path:
    return out / f"chunk_{index:06d}.npz"


def _save_chunk(path: Path, terms, x: np.ndarray, k: int) -> None:
    arrays = {name: getattr(terms, name) for name in QUANTITIES}
    for name in QUANTITIES:
        top = np.argsort(arrays[name])[::-1][:k]
        arrays[f"top_{name}_x"] = x[top]
    atomic_write(path, lambda f: np.savez(f, **arrays))


def run_sweep(uset: UncertainSet, estimate, n_samples: int, out, seed: int = 0, chunk: int = 2**16,
              k: int = 5, n_starts: int = 3, max_chunks: int | None = None,
              progress: bool | None = None) -> LemmaBounds | None:
    """Sweep ``n_samples`` Sobol states into directory ``out``; resume if chunks exist.

    ``max_chunks`` stops after computing that many new chunks (returns None, as an
    interruption would); otherwise the refined :class:`LemmaBounds` is returned and saved.
    ``progress``: a bar over the samples and one over the refinement (None: on a terminal
    only); unless it is False, a resumed sweep writes how many chunks it found to stderr.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    est = as_estimate(estimate)
    _check_manifest(out, sweep_config(uset, est, n_samples, seed, chunk))
    starts = range(0, n_samples, chunk)
    found = sum(_chunk_path(out, index).exists() for index in range(len(starts)))
    if found and progress is not False:
        print(f"resuming the sweep in {out}: {found} of {len(starts)} chunks found", file=sys.stderr)
    computed = 0
    with progress_bar(n_samples, "sweep", "sample", progress, unit_scale=True) as bar:
        for index, start in enumerate(starts):
            path = _chunk_path(out, index)
            if not path.exists():
                if max_chunks is not None and computed >= max_chunks:
                    return None
                x = sobol_points(uset.dim, start, min(chunk, n_samples - start), seed)
                _save_chunk(path, uset.terms(est, x), x, k)
                computed += 1
            bar.update(min(chunk, n_samples - start))
    bounds = bounds_from_extremes(uset, est, merge_extremes(out, len(starts), k), n_starts, progress=progress)
    atomic_write(out / SUMMARY, lambda f: f.write(json.dumps(_jsonable(asdict(bounds)), indent=1).encode()))
    return bounds


def merge_extremes(out, n_chunks: int, k: int = 5) -> Extremes:
    """Top-``k`` samples and failure count over the chunk files of a sweep directory."""
    ext = Extremes(k)
    for index in range(n_chunks):
        with np.load(_chunk_path(Path(out), index)) as z:
            ext.n += len(z["alpha"])
            ext.n_fail += int(np.count_nonzero(z["alpha"] >= 1.0))
            ext.n_sym_fail += int(np.count_nonzero(z["sym_deficit"] >= 0.0))
            for name in QUANTITIES:
                vals = np.concatenate([ext.values.get(name, []), np.sort(z[name])[::-1][:k]])
                pts = np.concatenate([ext.points.get(name, np.empty((0, z[f"top_{name}_x"].shape[1]))),
                                      z[f"top_{name}_x"]])
                top = np.argsort(vals)[::-1][:k]
                ext.values[name], ext.points[name] = vals[top], pts[top]
    return ext


def load_samples(out) -> dict:
    """All per-sample arrays of a finished or partial sweep directory, concatenated, (B,) each."""
    paths = sorted(Path(out).glob("chunk_*.npz"))
    parts = {name: [] for name in QUANTITIES}
    for path in paths:
        with np.load(path) as z:
            for name in QUANTITIES:
                parts[name].append(z[name])
    return {name: np.concatenate(v) if v else np.empty(0) for name, v in parts.items()}


def _jsonable(obj):
    if isinstance(obj, dict):
        return {key: _jsonable(val) for key, val in obj.items()}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj
