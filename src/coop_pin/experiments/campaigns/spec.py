"""A campaign's study spec: a TOML file read into a :class:`CampaignSpec`, and its jobs.

The file format is documented in ``docs/campaigns.md``. Every key is validated before any
job runs; a bad key raises :class:`~coop_pin.model.errors.ScenarioError` with ``path`` (the
spec file) and the dotted ``key`` (``"grid.payload_error"``).

Determinism: job ``i``'s parameters depend only on the spec and ``i``. Its random draws come
from ``numpy.random.default_rng(SeedSequence([campaign.seed, i]))``, never from the order in
which jobs run or from the worker that runs them.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from coop_pin.control.task_run import CONTROLLERS
from coop_pin.model.errors import ScenarioError
from coop_pin.model.scenario import TomlReader, scenario_path, toml_document, toml_text

KINDS = ("closed_loop", "lemma3", "identification")
ESTIMATES = ("nominal", "payload", "diagonal")
SETPOINTS = ("measured", "estimates")          # ObjectCoordinator anchor=True / anchor=False
BIAS_AXES = ("random", "x", "y", "z")          # axis of grasp_bias_orientation: per arm, object axes
#: Numeric closed-loop parameters: each may be fixed ([closed_loop]), a grid axis ([grid]) or
#: drawn uniformly per job ([random]); default value and the smallest value allowed.
NUMERIC = {"grasp_bias_position": (0.0, 0.0), "grasp_bias_orientation": (0.0, 0.0), "payload_mass": (0.0, 0.0),
           "payload_error": (0.0, -math.inf),
           "link_mass_error": (0.0, -1.0), "sensor_noise_force": (0.0, 0.0), "sensor_noise_torque": (0.0, 0.0),
           "kp": (1e3, 0.0)}
#: Other closed-loop settings (fixed only): default value and type.
CLOSED_LOOP = {"scenario": (None, str), "task": ("lift", str), "duration": (3.0, float),
               "controller": ("position_impedance", str), "rate": (1000.0, float), "motion_time": (None, float),
               "success_tolerance": (0.01, float), "grasp_bias_axis": ("random", str),
               "setpoints": ("measured", str), "blend": (1.0, float)}
#: Numeric identification parameters (fixed, grid or random): default and smallest value allowed.
IDENT_NUMERIC = {"kp": (1e5, 0.0), "push_force": (10.0, 0.0), "push_torque": (1.0, 0.0),
                 "wrench_noise_force": (0.0, 0.0), "wrench_noise_torque": (0.0, 0.0),
                 "pose_noise_position": (0.0, 0.0), "pose_noise_orientation": (0.0, 0.0),
                 "sensor_noise_force": (0.0, 0.0), "sensor_noise_torque": (0.0, 0.0)}
#: Other identification settings (fixed only): default value and type.
IDENTIFICATION = {"scenario": (None, str), "fit": ("translation", str), "rate": (2000.0, float),
                  "duration": (1.5, float), "cutoff_hz": (3.0, float)}
FITS = ("translation", "decoupled")
#: Lemma 3 sweep settings: default value and type.
LEMMA3 = {"robot": (None, str), "payload": ([0.0, 3.0], list), "payload_com": ([0.0, 0.0, 0.05], list),
          "link_error": (0.1, float), "link_seed": (0, int), "velocity_fraction": (1.0, float),
          "estimate": ("nominal", str), "estimate_c": (0.0, float), "samples": (None, int),
          "chunk": (65536, int), "top_k": (5, int)}


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign.

    Attributes
    ----------
    name : str
    kind : {"closed_loop", "lemma3", "identification"}
    seed : int
        Root of every job's random draws (closed loop) or the Sobol scrambling seed (Lemma 3).
    settings : dict
        The kind's table (``[closed_loop]``, ``[identification]`` or ``[lemma3]``) with defaults
        filled in; a ``scenario`` is an absolute path and ``scenario_sha256`` its digest.
    grid : dict of str -> list of float
        Grid axes; jobs run over their Cartesian product (axes in key order).
    random : dict of str -> (float, float)
        Uniform draws ``[low, high]`` per job.
    draws : int
        Jobs per grid point (closed loop, identification), each with its own draws.
    """

    name: str
    kind: str
    seed: int
    settings: dict
    grid: dict = field(default_factory=dict)
    random: dict = field(default_factory=dict)
    draws: int = 1

    @property
    def n_jobs(self) -> int:
        """Number of jobs: grid points x draws, or Sobol chunks for Lemma 3."""
        if self.kind == "lemma3":
            return -(-self.settings["samples"] // self.settings["chunk"])
        return math.prod(len(v) for v in self.grid.values()) * self.draws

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

    def job_params(self, index: int) -> dict:
        """Parameters of job ``index``: fixed settings, its grid point and its draws.

        Closed loop and identification: ``grid point = index // draws``; draws from ``SeedSequence([seed, index])``
        in the key order of ``random``; ``rng_seed`` seeds the job's own randomness (bias
        directions, sensor noise). Lemma 3: ``start`` and ``count`` of its Sobol chunk.
        """
        if self.kind == "lemma3":
            chunk, n = self.settings["chunk"], self.settings["samples"]
            return {**self.settings, "sobol_seed": self.seed, "start": index * chunk,
                    "count": min(chunk, n - index * chunk)}
        axes = list(itertools.product(*self.grid.values()))[index // self.draws] if self.grid else ()
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, index]))
        drawn = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in self.random.items()}
        return {**self.settings, **dict(zip(self.grid, axes)), **drawn,
                "rng_seed": int(rng.integers(2**63 - 1))}


def read_spec(path) -> CampaignSpec:
    """Read and validate the campaign spec TOML file at ``path`` (format: ``docs/campaigns.md``)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"campaign spec {path} does not exist")
    return spec_from_doc(toml_document(toml_text(path), path), path)


def spec_from_doc(doc: dict, path) -> CampaignSpec:
    """Validate a parsed spec ``doc``; ``path`` names the file in errors and anchors relative paths."""
    r = TomlReader(path)
    camp = r.get(doc, "campaign", dict)
    kind = r.choice(camp, "kind", KINDS, prefix="campaign.")
    r.known(doc, ("campaign", kind, "grid", "random"), "")
    r.known(camp, ("name", "kind", "seed", "draws"), "campaign.")
    name = r.get(camp, "name", str, Path(path).stem, "campaign.")
    seed = _integer(r, camp, "seed", 0, 0, "campaign.")
    draws = _integer(r, camp, "draws", 1, 1, "campaign.")
    table = r.get(doc, kind, dict)
    if kind == "lemma3":
        for key in ("grid", "random"):
            if key in doc:
                raise ScenarioError(path, key, "a lemma3 campaign has no grid or random draws (one sweep)")
        return CampaignSpec(name, kind, seed, _lemma3(r, table), draws=1)
    numeric = NUMERIC if kind == "closed_loop" else IDENT_NUMERIC
    settings = _closed_loop(r, table) if kind == "closed_loop" else _identification(r, table)
    grid = {k: _values(r, numeric, v, f"grid.{k}", k) for k, v in r.get(doc, "grid", dict, {}).items()}
    rand = {k: _interval(r, numeric, v, k) for k, v in r.get(doc, "random", dict, {}).items()}
    for key in set(grid) & set(rand) | (set(grid) | set(rand)) & set(table):
        raise ScenarioError(path, key, "set in more than one of [closed_loop], [grid], [random]")
    if kind == "closed_loop":
        _orientation_bias_needs_estimates(r, settings, grid, rand)
    return CampaignSpec(name, kind, seed, settings, grid, rand, draws)


def _orientation_bias_needs_estimates(r: TomlReader, settings: dict, grid: dict, rand: dict) -> None:
    """Refuse an orientation bias the coordinator would ignore: with ``setpoints = "measured"``
    (anchored at the measured EE poses) the grasp orientations never enter its setpoints."""
    key = "grasp_bias_orientation"
    values = [settings[key], *grid.get(key, []), *rand.get(key, [])]
    if settings["setpoints"] == "measured" and any(v != 0.0 for v in values):
        raise ScenarioError(r.path, "closed_loop.setpoints", 'expected "estimates" with a nonzero '
                            "grasp_bias_orientation (measured setpoints ignore grasp orientations)", "measured")


def _closed_loop(r: TomlReader, table: dict) -> dict:
    choices = {"controller": CONTROLLERS, "grasp_bias_axis": BIAS_AXES, "setpoints": SETPOINTS}
    out = _settings(r, table, "closed_loop", CLOSED_LOOP, NUMERIC, choices,
                    ("duration", "rate", "success_tolerance", "motion_time"))
    if not out["blend"] >= 0:
        raise ScenarioError(r.path, "closed_loop.blend", "expected a number >= 0, s", out["blend"])
    return out


def _identification(r: TomlReader, table: dict) -> dict:
    return _settings(r, table, "identification", IDENTIFICATION, IDENT_NUMERIC, {"fit": FITS},
                     ("rate", "duration", "cutoff_hz"))


def _settings(r: TomlReader, table: dict, kind: str, fixed: dict, numeric: dict, choices: dict,
              positive: tuple) -> dict:
    """The ``[kind]`` table of a closed-loop or identification spec, with defaults filled in.

    ``fixed`` maps each fixed setting to ``(default, type)``, ``numeric`` each numeric parameter
    to ``(default, minimum)`` (one value here; grid and random draws are read apart),
    ``choices`` a setting to its allowed values; the settings in ``positive`` must be > 0 where
    given. The scenario is resolved (:func:`_resolve_scenario`).
    """
    p = kind + "."
    r.known(table, (*fixed, *numeric), p)
    out = {k: r.get(table, k, t, d, p) for k, (d, t) in fixed.items()}
    _resolve_scenario(r, out, kind)
    for key, allowed in choices.items():
        out[key] = r.choice(table, key, allowed, out[key], p)
    for key in positive:
        if out[key] is not None and not out[key] > 0:
            raise ScenarioError(r.path, p + key, "expected a number > 0", out[key])
    for key in numeric:
        out[key] = _values(r, numeric, [table.get(key, numeric[key][0])], p + key, key)[0]
    return out


def _resolve_scenario(r: TomlReader, out: dict, kind: str) -> None:
    """Replace ``out["scenario"]`` (a file relative to the spec, else a shipped scenario's name)
    by its absolute file and add ``scenario_sha256``."""
    key, ref = f"{kind}.scenario", out["scenario"]
    if ref is None:
        raise ScenarioError(r.path, key, "missing: a scenario file (relative to the spec) or a shipped scenario's name")
    try:
        scenario = scenario_path(ref, relative_to=r.path.parent).resolve()
    except FileNotFoundError as e:
        raise ScenarioError(r.path, key, str(e), ref) from None
    out.update(scenario=str(scenario), scenario_sha256=file_digest(scenario))


def _lemma3(r: TomlReader, table: dict) -> dict:
    r.known(table, tuple(LEMMA3), "lemma3.")
    out = {k: r.get(table, k, t, d, "lemma3.") for k, (d, t) in LEMMA3.items()}
    for key in ("robot", "samples"):
        if out[key] is None:
            raise ScenarioError(r.path, f"lemma3.{key}", "missing")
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


def _interval(r: TomlReader, numeric: dict, value, key: str) -> tuple[float, float]:
    lo_hi = _values(r, numeric, value, f"random.{key}", key)
    if len(lo_hi) != 2 or not lo_hi[0] <= lo_hi[1]:
        raise ScenarioError(r.path, f"random.{key}", "expected [low, high] with low <= high", value)
    return tuple(lo_hi)


def _values(r: TomlReader, numeric: dict, value, key: str, param: str) -> list[float]:
    """``value`` (at dotted ``key``) as the values of the kind's numeric ``param`` (a key of
    ``numeric``: :data:`NUMERIC` or :data:`IDENT_NUMERIC`): finite numbers, each >= its minimum."""
    if param not in numeric:
        raise ScenarioError(r.path, key, f"unknown parameter; expected one of {sorted(numeric)}", value)
    values = r.numbers(value, key)
    if min(values) < numeric[param][1]:
        raise ScenarioError(r.path, key, f"expected values >= {numeric[param][1]}", value)
    return values


def _integer(r: TomlReader, table: dict, key: str, default: int, minimum: int, prefix: str) -> int:
    """``table[key]`` (``default`` if absent; reported as ``prefix + key``), an integer >= ``minimum``."""
    value = r.get(table, key, int, default, prefix)
    if value < minimum:
        raise ScenarioError(r.path, prefix + key, f"expected an integer >= {minimum}", value)
    return value


def file_digest(path) -> str:
    """SHA-256 of a file's bytes, hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
