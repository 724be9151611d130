"""The ``lemma3`` campaign kind: a Lemma 3 sweep cut into chunks of Sobol points.

Spec section ``[lemma3]`` (settings :data:`LEMMA3`; no grid, no random draws): the arm is a
registered one (``robot``) or arm ``arm`` of a scenario file (``scenario``, as that scenario
mounts it: its base and gravity), whose file, URDFs and mesh the spec records by SHA-256 and a
worker refuses once changed (:func:`.spec.scenario_system`); job ``i`` is
Sobol points ``i * chunk ..`` scrambled with ``campaign.seed``
(:func:`coop_pin.robust.sweep.chunk_record`); the report gives the sampled suprema and the
share of samples where (3.75) fails, and plots the histograms of alpha (3.75) and Phi (3.76).

``coop-pin bounds`` builds such a spec (:func:`lemma3_spec`), runs it with
:func:`~.engine.run_campaign` (resumable; serial, local cluster or a scheduler) and refines the
merged extremes of its chunks (:func:`sweep_store_bounds`), which writes ``summary.json`` into
the store. The numbers are those of :func:`coop_pin.robust.sweep.sweep_bounds` for the same
settings: the chunks are the same Sobol points, evaluated by the same code.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path

import numpy as np

from coop_pin.model.arm import Arm
from coop_pin.model.errors import FileFormatError, ScenarioError
from coop_pin.model.files import atomic_write
from coop_pin.model.scenario import TomlReader, urdf_files
from coop_pin.robust import DiagonalEstimate, nominal_estimate, payload_estimate
from coop_pin.robust.model_errors import TERM_NAMES
from coop_pin.robust.sweep import (
    HOPS,
    TOP_K,
    LemmaBounds,
    UncertainSet,
    bounds_from_extremes,
    chunk_record,
    merge_extremes,
)

from .report import histograms
from .spec import CampaignSpec, resolve_scenario, scenario_system
from .store import ATTR, DONE, check_layout, open_store

ESTIMATES = ("nominal", "payload", "diagonal")
#: Sweep settings: default value and type.
LEMMA3 = {"robot": (None, str), "scenario": (None, str), "arm": (0, int),
          "payload": ([0.0, 3.0], list), "payload_com": ([0.0, 0.0, 0.05], list),
          "link_error": (0.1, float), "link_seed": (0, int), "velocity_fraction": (1.0, float),
          "estimate": ("nominal", str), "estimate_c": (0.0, float), "samples": (None, int),
          "chunk": (65536, int), "top_k": (TOP_K, int)}
SUMMARY = "summary.json"
#: Plotted quantities and their axis labels.
HISTOGRAMS = {"alpha": "alpha (3.75), 1 (dimensionless)", "phi": "Phi (3.76), N m"}


# --- spec section ----------------------------------------------------------------------------

def read_section(r: TomlReader, doc: dict, draws: int) -> dict:
    """The ``[lemma3]`` table as CampaignSpec fields (one sweep: no grid, no random draws, one draw)."""
    table = r.get(doc, "lemma3", dict)
    for key in ("grid", "random"):
        if key in doc:
            raise ScenarioError(r.path, key, "a lemma3 campaign has no grid or random draws (one sweep)")
    return {"settings": _settings(r, table), "draws": 1}


def _settings(r: TomlReader, table: dict) -> dict:
    r.known(table, tuple(LEMMA3), "lemma3.")
    out = {k: r.get(table, k, t, d, "lemma3.") for k, (d, t) in LEMMA3.items()}
    _sweep_arm(r, table, out)
    if out["samples"] is None:
        raise ScenarioError(r.path, "lemma3.samples", "missing")
    lo_hi = r.numbers(out["payload"], "lemma3.payload", 2)           # [low, high], kg
    if not 0.0 <= lo_hi[0] <= lo_hi[1]:
        raise ScenarioError(r.path, "lemma3.payload", "expected [low, high] with 0 <= low <= high, kg", lo_hi)
    out.update(payload=lo_hi, payload_com=r.numbers(out["payload_com"], "lemma3.payload_com", 3))  # EE frame, m
    out["estimate"] = r.choice(table, "estimate", ESTIMATES, "nominal", "lemma3.")
    if out["estimate"] == "diagonal" and not out["estimate_c"] > 0:
        raise ScenarioError(r.path, "lemma3.estimate_c", "expected c > 0 of Lambda_hat = c I, kg m^2",
                            out["estimate_c"])
    for key in ("samples", "chunk", "top_k"):
        if out[key] < 1:
            raise ScenarioError(r.path, f"lemma3.{key}", "expected an integer >= 1", out[key])
    if not (0.0 <= out["link_error"] < 1.0 and out["velocity_fraction"] > 0):
        bad = "link_error" if not 0.0 <= out["link_error"] < 1.0 else "velocity_fraction"
        raise ScenarioError(r.path, f"lemma3.{bad}", "expected 0 <= link_error < 1 and velocity_fraction > 0",
                            out[bad])
    return out


def _sweep_arm(r: TomlReader, table: dict, out: dict) -> None:
    """Exactly one of ``robot`` (a registered arm) and ``scenario`` (with ``arm``, an index into
    its arms); a scenario is resolved and recorded with its files' SHA-256 (:func:`.spec.resolve_scenario`)."""
    if (out["robot"] is None) == (out["scenario"] is None):
        raise ScenarioError(r.path, "lemma3.robot", "give exactly one of 'robot' (a registered arm) or 'scenario' "
                            "(a scenario file, with 'arm' its index)")
    if out["robot"] is not None:
        if "arm" in table:
            raise ScenarioError(r.path, "lemma3.arm", "only with 'scenario'", table["arm"])
        del out["scenario"], out["arm"]
        return
    del out["robot"]
    resolve_scenario(r, out, "lemma3")
    n_arms = len(urdf_files(out["scenario"]))
    if not 0 <= out["arm"] < n_arms:
        raise ScenarioError(r.path, "lemma3.arm", f"an arm index of {out['scenario']}: 0 to {n_arms - 1}", out["arm"])


def lemma3_spec(robot: str | None, payload, payload_com, link_error: float, samples: int, seed: int = 0,
                chunk: int = 2**16, estimate: str = "nominal", estimate_c: float = 0.0, top_k: int = TOP_K,
                name: str | None = None, link_seed: int | None = None, scenario=None, arm: int = 0) -> CampaignSpec:
    """The validated ``lemma3`` campaign of a sweep over registered arm ``robot``, or (``robot``
    None) over arm ``arm`` of the scenario file ``scenario``: ``seed`` seeds the Sobol scrambling
    and, unless ``link_seed`` is given, the link errors."""
    table = {"payload": [float(p) for p in payload], "payload_com": [float(c) for c in payload_com],
             "link_error": float(link_error), "link_seed": int(seed if link_seed is None else link_seed),
             "samples": int(samples), "chunk": int(chunk),
             "estimate": estimate, "estimate_c": float(estimate_c), "top_k": int(top_k)}
    table.update({"robot": robot} if robot is not None else {"scenario": str(scenario), "arm": int(arm)})
    fields = read_section(TomlReader("<lemma3 sweep>"), {"lemma3": table}, 1)
    label = robot if robot is not None else f"{Path(scenario).stem}-arm{arm}"
    return CampaignSpec(name or f"lemma3-{label}", "lemma3", int(seed), **fields)


def n_jobs(spec: CampaignSpec) -> int:
    """The Sobol chunks: ``ceil(samples / chunk)``."""
    return -(-spec.settings["samples"] // spec.settings["chunk"])


def job_params(spec: CampaignSpec, index: int) -> dict:
    """The settings, ``sobol_seed`` and ``start``, ``count`` of job ``index``'s Sobol chunk."""
    chunk, n = spec.settings["chunk"], spec.settings["samples"]
    return {**spec.settings, "sobol_seed": spec.seed, "start": index * chunk, "count": min(chunk, n - index * chunk)}


def result_shapes(spec: CampaignSpec) -> dict[str, tuple]:
    """Two arrays a job (:data:`ROW`): ``terms``, every quantity of
    :data:`~coop_pin.robust.model_errors.TERM_NAMES` (rows, in that order) per sample, ``(11, chunk)``,
    and ``top_x``, the unit-cube points of each quantity's ``top_k`` largest values, ``(11, top_k, dim)``,
    descending. Two arrays, not one per quantity: each array a job writes or a merge reads costs a few
    ms of Zarr's own machinery whatever its size (22 per-quantity arrays: ~1 us a sample of the sweep)."""
    s = spec.settings
    dim = _setup(s)[0].dim
    return {"terms": (len(TERM_NAMES), s["chunk"]), "top_x": (len(TERM_NAMES), s["top_k"], dim)}


#: The rows of the stored ``terms`` and ``top_x`` (:func:`result_shapes`), by quantity
ROW = {name: row for row, name in enumerate(TERM_NAMES)}


# --- job -------------------------------------------------------------------------------------

def run_job(p: dict) -> tuple[dict, str]:
    """One Sobol chunk of the sweep (:func:`coop_pin.robust.sweep.chunk_record`) as the two arrays of
    :func:`result_shapes`, NaN-padded to ``chunk`` samples and ``top_k`` points."""
    uset, est = _setup(p)
    rec = chunk_record(uset, est, p["start"], p["count"], p["sobol_seed"], p["top_k"])
    terms = np.empty((len(TERM_NAMES), p["chunk"]))    # filled row by row below: one pass over its MB, not two
    terms[:, p["count"]:] = np.nan
    top_x = np.full((len(TERM_NAMES), p["top_k"], uset.dim), np.nan)
    for name, row in ROW.items():
        terms[row, :p["count"]] = rec[name]
        top_x[row, :len(rec[f"top_{name}_x"])] = rec[f"top_{name}_x"]
    return {"terms": terms, "top_x": top_x}, ""


def _setup(s: dict):
    return lemma3_setup(sweep_arm_key(s), tuple(s["payload"]), tuple(s["payload_com"]), s["link_error"],
                        s["link_seed"], s["velocity_fraction"], s["estimate"], s["estimate_c"])


def sweep_arm_key(s: dict) -> tuple:
    """The swept arm, hashable: ``("robot", name)`` or ``("scenario", settings of it, index)``."""
    if "robot" in s:
        return ("robot", s["robot"])
    recorded = tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in sorted(s.items())
                     if k in ("scenario", "scenario_sha256", "urdf_sha256", "mesh_sha256"))
    return ("scenario", recorded, s["arm"])


def sweep_arm(key: tuple) -> Arm:
    """The arm of ``key`` (:func:`sweep_arm_key`): a registered arm at the origin, or a scenario's arm as
    the scenario mounts it (its base and gravity), the scenario refused if a recorded file changed."""
    if key[0] == "robot":
        return Arm.from_robot(key[1])
    settings = {k: list(v) if isinstance(v, tuple) else v for k, v in key[1]}
    return scenario_system(settings).arms[key[2]]


@lru_cache(maxsize=8)
def lemma3_setup(arm_key: tuple, payload: tuple, com: tuple, link_error: float, link_seed: int,
                 velocity_fraction: float, estimate: str, c: float):
    """The :class:`UncertainSet` and the estimate design of a Lemma 3 sweep, once per process."""
    arm = sweep_arm(arm_key)
    uset = UncertainSet(arm, payload, com, link_error, seed=link_seed, velocity_fraction=velocity_fraction)
    if estimate == "nominal":
        return uset, nominal_estimate(arm)
    if estimate == "payload":
        return uset, payload_estimate(arm, uset.payload_range, uset.payload_com)
    return uset, DiagonalEstimate(c, gamma_arm=arm)


# --- report ----------------------------------------------------------------------------------

def report_table(spec: CampaignSpec, r: dict) -> str:
    """Chunks done, the sampled supremum of each quantity, and where (3.75) fails (alpha >= 1)."""
    done = r["status"] == DONE
    alpha = r["results/terms"][done, ROW["alpha"]].ravel()
    alpha = alpha[~np.isnan(alpha)]
    lines = [f"Lemma 3 sweep: {done.sum()}/{len(done)} chunks, {len(alpha)} samples (sampled, not refined)"]
    for name in TERM_NAMES:
        x = r["results/terms"][done, ROW[name]]
        lines.append(f"  sup {name:18s} {np.nanmax(x) if x.size else np.nan:12.5g}")
    lines.append(f"  (3.75) fails (alpha >= 1) at {int((alpha >= 1).sum())} samples "
                 f"({100 * np.mean(alpha >= 1) if len(alpha) else np.nan:.2f}%)")
    return "\n".join(lines)


def figures(spec: CampaignSpec, r: dict) -> dict:
    """``histograms``: alpha (with the line alpha = 1, above which (3.75) fails) and Phi of the sampled points."""
    panels = [(_sampled(spec, r, n), label) for n, label in HISTOGRAMS.items()]
    return {"histograms": histograms(panels, "samples", marks={0: (1.0, "alpha = 1: (3.75) fails above")})}


def _sampled(spec: CampaignSpec, r: dict, name: str) -> np.ndarray:
    """``name`` at the sampled points of the done chunks (the NaN padding of the last one left out)."""
    done = np.flatnonzero(r["status"] == DONE)
    terms = r["results/terms"]
    return np.concatenate([terms[i, ROW[name], :job_params(spec, i)["count"]] for i in done] + [np.empty(0)])


def sweep_store_bounds(store, n_starts: int | None = None, hops: int = HOPS) -> LemmaBounds:
    """Refined Lemma 3 bounds from a complete ``lemma3`` store (``n_starts``, ``hops``: those of
    :func:`~coop_pin.robust.sweep.bounds_from_extremes`); also written to ``STORE/summary.json``.

    Raises
    ------
    FileFormatError
        ``store`` is not a campaign store, not a complete lemma3 sweep, or a lemma3 store whose
        results are not the arrays of :func:`result_shapes` (one per quantity: an older layout).
    """
    group = open_store(store, mode="r")
    spec = CampaignSpec.from_dict(group.attrs[ATTR]["spec"])
    status = group["status"][:]
    if spec.kind != "lemma3" or not np.all(status == DONE):
        raise FileFormatError(store, f"a {spec.kind} store with {int((status == DONE).sum())}/{len(status)} jobs "
                              "done", "a complete lemma3 sweep (run it again to resume)")
    check_layout(store, group, result_shapes(spec))
    uset, est = _setup(spec.settings)
    bounds = bounds_from_extremes(uset, est, merge_extremes(_records(group, len(status)), spec.settings["top_k"]),
                                  n_starts, hops)
    atomic_write(Path(store) / SUMMARY, lambda f: f.write(json.dumps(_jsonable(asdict(bounds)), indent=1).encode()))
    return bounds


#: Chunk records read from a store in one call per array: each call costs ~1 ms of Zarr's own
#: machinery
READ_BLOCK = 8


def _records(group, n_jobs: int):
    """The :func:`~coop_pin.robust.sweep.chunk_record` dicts of a store's ``n_jobs`` chunks, in order,
    :data:`READ_BLOCK` chunks per read of each of the two arrays (:func:`result_shapes`)."""
    for begin in range(0, n_jobs, READ_BLOCK):
        terms, top_x = (group[f"results/{n}"][begin:begin + READ_BLOCK] for n in ("terms", "top_x"))
        for i in range(len(terms)):
            yield {**{name: terms[i, row] for name, row in ROW.items()},
                   **{f"top_{name}_x": top_x[i, row] for name, row in ROW.items()}}


def _jsonable(obj):
    if isinstance(obj, dict):
        return {key: _jsonable(val) for key, val in obj.items()}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj
