"""A campaign's validated spec, and what every kind's spec section is read and run with.

:class:`CampaignSpec` is plain data (what the store keeps and a worker rebuilds from). The
spec file itself is read by :func:`.kinds.read_spec`, which dispatches its ``[KIND]`` table to
the kind's module; the helpers here read the pieces the kinds share: a table of fixed
settings, the numeric parameters of ``[grid]`` and ``[random]``, the scenario reference. A bad
key raises :class:`~coop_pin.model.errors.ScenarioError` with ``path`` (the spec file) and the
dotted ``key`` (``"grid.payload_error"``).

Determinism of the grid kinds (closed loop, identification): job ``i``'s parameters depend
only on the spec and ``i`` (:func:`grid_job_params`). Its random draws come from
``numpy.random.default_rng(SeedSequence([campaign.seed, i]))``, never from the order in which
jobs run or from the worker that runs them.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np

from coop_pin.dynamics.system import load_scenario
from coop_pin.model.errors import FileFormatError, ScenarioError
from coop_pin.model.scenario import TomlReader, mesh_file, scenario_path, urdf_files


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign.

    Attributes
    ----------
    name : str
    kind : {"closed_loop", "lemma3", "identification"}
        The key of its module in :data:`.kinds.KINDS`.
    seed : int
        Root of every job's random draws (grid kinds) or the Sobol scrambling seed (Lemma 3).
    settings : dict
        The kind's table (``[closed_loop]``, ``[identification]`` or ``[lemma3]``) with defaults
        filled in; a ``scenario`` is an absolute path and ``scenario_sha256`` its digest; a
        scenario with arms from URDF files adds ``urdf_sha256`` (per arm a digest or None), one
        whose object is a mesh ``mesh_sha256`` (the mesh file's digest).
    grid : dict of str -> list of float
        Grid axes; jobs run over their Cartesian product (axes in key order).
    random : dict of str -> (float, float)
        Uniform draws ``[low, high]`` per job.
    draws : int
        Jobs per grid point (grid kinds), each with its own draws.
    """

    name: str
    kind: str
    seed: int
    settings: dict
    grid: dict = field(default_factory=dict)
    random: dict = field(default_factory=dict)
    draws: int = 1

    def as_dict(self) -> dict:
        """Plain data (TOML/JSON types only): what the store keeps and workers rebuild from."""
        return {"name": self.name, "kind": self.kind, "seed": self.seed, "settings": dict(self.settings),
                "grid": {k: list(v) for k, v in self.grid.items()},
                "random": {k: list(v) for k, v in self.random.items()}, "draws": self.draws}

    @classmethod
    def from_dict(cls, d: dict) -> CampaignSpec:
        """Inverse of :meth:`as_dict` (no validation: the dict came from a validated spec)."""
        return cls(d["name"], d["kind"], int(d["seed"]), dict(d["settings"]),
                   {k: list(v) for k, v in d["grid"].items()}, {k: tuple(v) for k, v in d["random"].items()},
                   int(d["draws"]))


class Numeric(NamedTuple):
    """A numeric parameter of a grid kind: fixed in the kind's table, a grid axis or a random interval."""

    default: float
    minimum: float    # smallest value allowed
    unit: str         # on report axes


# --- the jobs of a grid kind ---------------------------------------------------------------

def grid_n_jobs(spec: CampaignSpec) -> int:
    """Jobs of a grid kind: grid points x draws."""
    return math.prod(len(v) for v in spec.grid.values()) * spec.draws


def grid_job_params(spec: CampaignSpec, index: int) -> dict:
    """Parameters of job ``index`` of a grid kind: fixed settings, its grid point and its draws.

    Grid point ``index // draws``; draws from ``SeedSequence([seed, index])`` in the key order of
    ``random``; ``rng_seed`` (the same generator's next integer) seeds the job's own randomness.
    """
    axes = list(itertools.product(*spec.grid.values()))[index // spec.draws] if spec.grid else ()
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, index]))
    drawn = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in spec.random.items()}
    return {**spec.settings, **dict(zip(spec.grid, axes)), **drawn, "rng_seed": int(rng.integers(2**63 - 1))}


def grid_points(spec: CampaignSpec) -> list[tuple[dict, slice]]:
    """Each grid point of a grid kind (axis name -> value; ``{}`` without a grid) and its jobs."""
    points = list(itertools.product(*spec.grid.values())) or [()]
    return [(dict(zip(spec.grid, point)), slice(g * spec.draws, (g + 1) * spec.draws))
            for g, point in enumerate(points)]


# --- reading a grid kind's section ---------------------------------------------------------

def read_grid_section(r: TomlReader, doc: dict, kind: str, fixed: dict, numeric: dict, choices: dict,
                      positive: tuple, draws: int) -> dict:
    """The ``[kind]``, ``[grid]`` and ``[random]`` tables of a grid kind, as CampaignSpec fields.

    ``fixed`` maps each fixed setting to ``(default, type)``, ``numeric`` each numeric parameter
    to its :class:`Numeric`, ``choices`` a setting to its allowed values; the settings in
    ``positive`` must be > 0 where given. A numeric parameter is set in one place only.
    """
    table = r.get(doc, kind, dict)
    settings = _settings(r, table, kind, fixed, numeric, choices, positive)
    grid = {k: numeric_values(r, numeric, v, f"grid.{k}", k) for k, v in r.get(doc, "grid", dict, {}).items()}
    rand = {k: _interval(r, numeric, v, k) for k, v in r.get(doc, "random", dict, {}).items()}
    for key in set(grid) & set(rand) | (set(grid) | set(rand)) & set(table):
        raise ScenarioError(r.path, key, f"set in more than one of [{kind}], [grid], [random]")
    return {"settings": settings, "grid": grid, "random": rand, "draws": draws}


def _settings(r: TomlReader, table: dict, kind: str, fixed: dict, numeric: dict, choices: dict,
              positive: tuple) -> dict:
    """The ``[kind]`` table with defaults filled in; the scenario resolved (:func:`resolve_scenario`)."""
    p = kind + "."
    r.known(table, (*fixed, *numeric), p)
    out = {k: r.get(table, k, t, d, p) for k, (d, t) in fixed.items()}
    resolve_scenario(r, out, kind)
    for key, allowed in choices.items():
        out[key] = r.choice(table, key, allowed, out[key], p)
    for key in positive:
        if out[key] is not None and not out[key] > 0:
            raise ScenarioError(r.path, p + key, "expected a number > 0", out[key])
    for key in numeric:
        out[key] = numeric_values(r, numeric, [table.get(key, numeric[key].default)], p + key, key)[0]
    return out


def resolve_scenario(r: TomlReader, out: dict, kind: str) -> None:
    """Replace ``out["scenario"]`` (a file relative to the spec, else a shipped scenario's name)
    by its absolute file and add ``scenario_sha256`` (and ``urdf_sha256`` when an arm reads a URDF,
    ``mesh_sha256`` when the object is a mesh)."""
    key, ref = f"{kind}.scenario", out["scenario"]
    if ref is None:
        raise ScenarioError(r.path, key, "missing: a scenario file (relative to the spec) or a shipped scenario's name")
    try:
        scenario = scenario_path(ref, relative_to=r.path.parent).resolve()
    except FileNotFoundError as e:
        raise ScenarioError(r.path, key, str(e), ref) from None
    out.update(scenario=str(scenario), scenario_sha256=file_digest(scenario))
    urdfs, mesh = urdf_files(scenario), mesh_file(scenario)
    if any(urdfs):
        out["urdf_sha256"] = [u and file_digest(u) for u in urdfs]
    if mesh is not None:
        out["mesh_sha256"] = file_digest(mesh)


def _interval(r: TomlReader, numeric: dict, value, key: str) -> tuple[float, float]:
    lo_hi = numeric_values(r, numeric, value, f"random.{key}", key)
    if len(lo_hi) != 2 or not lo_hi[0] <= lo_hi[1]:
        raise ScenarioError(r.path, f"random.{key}", "expected [low, high] with low <= high", value)
    return tuple(lo_hi)


def numeric_values(r: TomlReader, numeric: dict, value, key: str, param: str) -> list[float]:
    """``value`` (at dotted ``key``) as the values of the kind's numeric ``param`` (a key of
    ``numeric``): finite numbers, each >= its minimum."""
    if param not in numeric:
        raise ScenarioError(r.path, key, f"unknown parameter; expected one of {sorted(numeric)}", value)
    values = r.numbers(value, key)
    if min(values) < numeric[param].minimum:
        raise ScenarioError(r.path, key, f"expected values >= {numeric[param].minimum}", value)
    return values


def integer(r: TomlReader, table: dict, key: str, default: int, minimum: int, prefix: str) -> int:
    """``table[key]`` (``default`` if absent; reported as ``prefix + key``), an integer >= ``minimum``."""
    value = r.get(table, key, int, default, prefix)
    if value < minimum:
        raise ScenarioError(r.path, prefix + key, f"expected an integer >= {minimum}", value)
    return value


# --- the scenario a worker rebuilds ---------------------------------------------------------

def file_digest(path) -> str:
    """SHA-256 of a file's bytes, hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def scenario_system(settings: dict):
    """The scenario of a kind's ``settings`` (``scenario``, ``scenario_sha256`` and, where the
    spec recorded them, ``urdf_sha256`` and ``mesh_sha256``: :func:`resolve_scenario`), once per
    process; refused if the file, a URDF file it reads or its object's mesh changed since the spec
    was read (:class:`~coop_pin.model.errors.ScenarioError` at ``arms[i].urdf`` or ``object.mesh``)."""
    urdf_sha256 = settings.get("urdf_sha256")
    return _scenario_system(settings["scenario"], settings["scenario_sha256"],
                            None if urdf_sha256 is None else tuple(urdf_sha256), settings.get("mesh_sha256"))


@lru_cache(maxsize=8)
def _scenario_system(path: str, sha256: str, urdf_sha256: tuple | None, mesh_sha256: str | None):
    if file_digest(path) != sha256:
        raise FileFormatError(path, "the scenario file changed since the campaign was created",
                              f"the file with SHA-256 {sha256}")
    return load_scenario(path, urdf_sha256=urdf_sha256, mesh_sha256=mesh_sha256)
