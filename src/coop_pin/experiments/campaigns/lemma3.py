"""The Lemma 3 sweep as a campaign: a spec from the sweep's settings, and its bounds from the store.

``coop-pin bounds`` builds a ``lemma3`` spec (:func:`lemma3_spec`), runs it with
:func:`~.engine.run_campaign` (resumable; serial, local cluster or a scheduler) and refines the
merged extremes of its chunks (:func:`sweep_store_bounds`), which writes ``summary.json`` into
the store. The numbers are those of :func:`coop_pin.robust.sweep.sweep_bounds` for the same
settings: the chunks are the same Sobol points, evaluated by the same code.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from coop_pin.model.errors import FileFormatError
from coop_pin.model.files import atomic_write
from coop_pin.robust.model_errors import TERM_NAMES
from coop_pin.robust.sweep import LemmaBounds, bounds_from_extremes, merge_extremes

from .jobs import lemma3_setup
from .spec import CampaignSpec, spec_from_doc
from .store import ATTR, DONE, open_store

SUMMARY = "summary.json"


def lemma3_spec(robot: str, payload, payload_com, link_error: float, samples: int, seed: int = 0,
                chunk: int = 2**16, estimate: str = "nominal", estimate_c: float = 0.0, top_k: int = 5,
                name: str | None = None) -> CampaignSpec:
    """The validated ``lemma3`` campaign of a sweep (``seed`` seeds the link errors and the Sobol scrambling)."""
    doc = {"campaign": {"name": name or f"lemma3-{robot}", "kind": "lemma3", "seed": int(seed)},
           "lemma3": {"robot": robot, "payload": [float(p) for p in payload],
                      "payload_com": [float(c) for c in payload_com], "link_error": float(link_error),
                      "link_seed": int(seed), "samples": int(samples), "chunk": int(chunk), "estimate": estimate,
                      "estimate_c": float(estimate_c), "top_k": int(top_k)}}
    return spec_from_doc(doc, "<lemma3 sweep>")


def sweep_store_bounds(store, n_starts: int = 3) -> LemmaBounds:
    """Refined Lemma 3 bounds from a complete ``lemma3`` store; also written to ``STORE/summary.json``.

    Raises
    ------
    FileFormatError
        ``store`` is not a campaign store, or not a complete lemma3 sweep.
    """
    group = open_store(store, mode="r")
    spec = CampaignSpec.from_dict(group.attrs[ATTR]["spec"])
    status = group["status"][:]
    if spec.kind != "lemma3" or not np.all(status == DONE):
        raise FileFormatError(store, f"a {spec.kind} store with {int((status == DONE).sum())}/{len(status)} jobs "
                              "done", "a complete lemma3 sweep (run it again to resume)")
    s = spec.settings
    uset, est = lemma3_setup(s["robot"], tuple(s["payload"]), tuple(s["payload_com"]), s["link_error"],
                             s["link_seed"], s["velocity_fraction"], s["estimate"], s["estimate_c"])
    names = [*TERM_NAMES, *(f"top_{q}_x" for q in TERM_NAMES)]
    records = ({n: group[f"results/{n}"][i] for n in names} for i in range(len(status)))
    bounds = bounds_from_extremes(uset, est, merge_extremes(records, s["top_k"]), n_starts)
    atomic_write(Path(store) / SUMMARY, lambda f: f.write(json.dumps(_jsonable(asdict(bounds)), indent=1).encode()))
    return bounds


def _jsonable(obj):
    if isinstance(obj, dict):
        return {key: _jsonable(val) for key, val in obj.items()}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj
