"""Campaign specs: typed refusals naming the key, and job parameters that depend only on (spec, index)."""

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from coop_pin.experiments.campaigns import job_params, n_jobs, read_spec, spec_from_doc
from coop_pin.model.errors import ScenarioError

SCENARIO = Path(__file__).resolve().parents[1] / "robots" / "dual_panda_beam.toml"


def closed_loop_doc(**changes) -> dict:
    doc = {"campaign": {"name": "t", "kind": "closed_loop", "seed": 7, "draws": 3},
           "closed_loop": {"scenario": str(SCENARIO), "duration": 0.1},
           "grid": {"grasp_bias_position": [0.0, 0.01], "payload_error": [-1.0, 0.0, 1.0]},
           "random": {"link_mass_error": [-0.1, 0.1], "sensor_noise_force": [0.0, 2.0]}}
    for dotted, value in changes.items():
        table, key = dotted.split("__")
        if value is None:
            doc[table].pop(key)
        else:
            doc[table][key] = value
    return doc


@pytest.mark.parametrize("changes, key", [
    ({"campaign__kind": "monte_carlo"}, "campaign.kind"),
    ({"campaign__seed": -1}, "campaign.seed"),
    ({"campaign__seed": True}, "campaign.seed"),                  # a bool is no integer
    ({"campaign__draws": 0}, "campaign.draws"),
    ({"campaign__colour": "red"}, "campaign.colour"),
    ({"closed_loop__scenario": None}, "closed_loop.scenario"),
    ({"closed_loop__scenario": "no_such_file.toml"}, "closed_loop.scenario"),
    ({"closed_loop__duration": -1.0}, "closed_loop.duration"),
    ({"closed_loop__motion_time": 0.0}, "closed_loop.motion_time"),
    ({"closed_loop__controller": "pid"}, "closed_loop.controller"),
    ({"grid__wind_speed": [1.0]}, "grid.wind_speed"),
    ({"grid__grasp_bias_position": [-0.01]}, "grid.grasp_bias_position"),
    ({"grid__payload_error": []}, "grid.payload_error"),
    ({"random__link_mass_error": [0.1, -0.1]}, "random.link_mass_error"),
    ({"random__payload_error": [0.0, 1.0]}, "payload_error"),      # also on the grid
])
def test_bad_closed_loop_spec_names_the_key(changes, key):
    with pytest.raises(ScenarioError) as err:
        spec_from_doc(closed_loop_doc(**changes), "spec.toml")
    assert err.value.key == key and err.value.path == "spec.toml"


def test_an_unknown_key_names_the_closest_known_one():
    doc = closed_loop_doc()
    doc["closed_loop"]["duraton"] = 1.0
    with pytest.raises(ScenarioError) as err:
        spec_from_doc(doc, "spec.toml")
    assert (err.value.key, err.value.closest) == ("closed_loop.duraton", "closed_loop.duration")


@pytest.mark.parametrize("table, key", [({"robot": "panda"}, "lemma3.samples"),
                                        ({"robot": "panda", "samples": 10, "payload": [2.0, 1.0]}, "lemma3.payload"),
                                        ({"robot": "panda", "samples": 10, "estimate": "diagonal"},
                                         "lemma3.estimate_c"),
                                        ({"robot": "panda", "samples": 10, "chunk": 0}, "lemma3.chunk")])
def test_bad_lemma3_spec_names_the_key(table, key):
    with pytest.raises(ScenarioError) as err:
        spec_from_doc({"campaign": {"kind": "lemma3"}, "lemma3": table}, "s.toml")
    assert err.value.key == key


def test_spec_file_is_read_relative_to_itself(tmp_path):
    (tmp_path / "s.toml").write_text(f'[campaign]\nkind = "closed_loop"\n[closed_loop]\nscenario = '
                                     f'"{SCENARIO.name}"\n')
    with pytest.raises(ScenarioError) as err:
        read_spec(tmp_path / "s.toml")
    assert err.value.key == "closed_loop.scenario"            # not beside the spec
    (tmp_path / SCENARIO.name).write_bytes(SCENARIO.read_bytes())
    spec = read_spec(tmp_path / "s.toml")
    assert spec.settings["scenario"] == str(tmp_path / SCENARIO.name) and n_jobs(spec) == 1
    (tmp_path / "named.toml").write_text('[campaign]\nkind = "closed_loop"\n'
                                         '[closed_loop]\nscenario = "dual_panda_beam"\n')
    named = read_spec(tmp_path / "named.toml").settings                # a shipped scenario by name
    assert Path(named["scenario"]).read_bytes() == SCENARIO.read_bytes() and Path(named["scenario"]).is_absolute()
    (tmp_path / "bad.toml").write_text("[campaign\n")
    with pytest.raises(ScenarioError) as err:
        read_spec(tmp_path / "bad.toml")
    assert err.value.key == "<file>"
    (tmp_path / "latin1.toml").write_bytes('[campaign]\nname = "\xe9t\xe9"\n'.encode("latin-1"))
    with pytest.raises(ScenarioError) as err:
        read_spec(tmp_path / "latin1.toml")
    assert (err.value.path, err.value.key) == (str(tmp_path / "latin1.toml"), "<file>")


def test_jobs_follow_the_grid_and_draw_from_seed_and_index_only():
    spec = spec_from_doc(closed_loop_doc(), "spec.toml")
    assert n_jobs(spec) == 2 * 3 * 3
    expected_points = [(b, m) for b in (0.0, 0.01) for m in (-1.0, 0.0, 1.0)]   # written out: key order
    forward = [job_params(spec, i) for i in range(n_jobs(spec))]
    backward = {i: job_params(spec, i) for i in reversed(range(n_jobs(spec)))}
    for i, p in enumerate(forward):
        assert p == backward[i], "a job's parameters must not depend on the order of evaluation"
        assert (p["grasp_bias_position"], p["payload_error"]) == expected_points[i // 3]
        assert -0.1 <= p["link_mass_error"] <= 0.1 and 0.0 <= p["sensor_noise_force"] <= 2.0
    draws = np.array([p["link_mass_error"] for p in forward])
    assert len(set(draws)) == len(draws), "each job has its own draws"
    rng = np.random.default_rng(np.random.SeedSequence([7, 5]))                 # the documented derivation
    assert forward[5]["link_mass_error"] == rng.uniform(-0.1, 0.1)
    assert json.loads(json.dumps(forward)) == forward, "what crosses the wire is plain data"
    other = spec_from_doc(closed_loop_doc(campaign__seed=8), "spec.toml")
    assert job_params(other, 5)["link_mass_error"] != forward[5]["link_mass_error"]


def test_lemma3_jobs_are_the_sobol_chunks():
    spec = spec_from_doc({"campaign": {"kind": "lemma3", "seed": 4},
                          "lemma3": {"robot": "panda", "samples": 1000, "chunk": 300}}, "s.toml")
    chunks = [(job_params(spec, i)["start"], job_params(spec, i)["count"]) for i in range(n_jobs(spec))]
    assert chunks == [(0, 300), (300, 300), (600, 300), (900, 100)]
    assert {job_params(spec, i)["sobol_seed"] for i in range(4)} == {4}
    assert list(itertools.chain.from_iterable(range(s, s + c) for s, c in chunks)) == list(range(1000))


def test_the_example_spec_is_a_valid_campaign_of_at_least_500_runs():
    spec = read_spec(Path(__file__).resolve().parents[1] / "campaigns" / "dual_panda_lift_robustness.toml")
    assert spec.kind == "closed_loop" and n_jobs(spec) >= 500
    assert Path(spec.settings["scenario"]).read_bytes() == SCENARIO.read_bytes()
    assert set(spec.grid) == {"grasp_bias_position", "payload_mass"}
