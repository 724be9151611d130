"""Scenario loading: shipped files close the chain; every bad file names file and key."""

from pathlib import Path

import numpy as np
import pytest

from coop_pin import ScenarioError, load_scenario
from coop_pin.model.scenario import KEYS, scenario_path, shipped_scenarios

CLOSURE_TOL = 1e-10
ROOT = Path(__file__).resolve().parents[1]
BEAM = (ROOT / "robots" / "dual_panda_beam.toml").read_text()
MIXED = (ROOT / "robots" / "panda_ur5_beam.toml").read_text()


def test_shipped_scenarios_close_the_chain(systems):
    shipped = {"dual_panda_beam", "dual_baxter_box", "tri_hetero_plate", "panda_ur5_beam", "tiago_dual_box",
               "talos_box", "pr2_tray", "dual_z1_beam", "quad_mixed_plate", "dual_panda_panel"}
    assert shipped <= set(systems)
    for name, system in systems.items():
        res = system.closure_residual(system.q0, system.object_pose0)
        assert res.max() <= CLOSURE_TOL, f"{name}: closure residual {res}"
        for arm, q in zip(system.arms, system.q0):
            assert np.all(q >= arm.lower) and np.all(q <= arm.upper), f"{name}: {arm.name} outside limits"


def test_dual_panda_beam_is_the_thesis_setup(systems):
    s = systems["dual_panda_beam"]
    assert s.N == 2 and s.object.mass == 1.75 and all(a.nv == 7 for a in s.arms)
    assert np.allclose([g.translation[1] for g in s.grasps], [-0.4, 0.4])


def test_object_pose_follows_from_arm_one(systems):
    s = systems["tri_hetero_plate"]
    assert (s.object_pose(s.q0).inverse() * s.object_pose0).isIdentity(1e-12)


def test_project_velocity_respects_every_grasp(systems):
    s = systems["tri_hetero_plate"]
    rng = np.random.default_rng(0)
    v = s.project_velocity(s.q0, [rng.normal(size=a.nv) for a in s.arms])
    t = s.object_twist(s.q0, v)
    G = s.grasp_matrix(s.q0)
    for i, (arm, q, vi) in enumerate(zip(s.arms, s.q0, v)):
        assert np.allclose(arm.jacobian(q) @ vi, G[:, 6 * i:6 * i + 6].T @ t, atol=1e-10), f"arm {i}"
    again = s.project_velocity(s.q0, v)
    assert all(np.allclose(a, b, atol=1e-10) for a, b in zip(again, v)), "projection is not idempotent"


def _write(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


BAD_CASES = {                                    # text, key, the offending value
    "missing key": (BEAM.replace("mass = 1.75\n", ""), "object.mass", None),
    "unknown robot": (BEAM.replace('robot = "panda"', 'robot = "pandora"', 1), "arms[0].robot", "pandora"),
    "q0 length": (BEAM.replace("q0 = [0.0, 0.3, 0.0, -1.8, 0.0, 2.1, 0.8]", "q0 = [0.0, 0.3]", 1),
                  "arms[0].q0", [0.0, 0.3]),
    "q0 of a 7-DoF arm for the 6-DoF UR5": (MIXED.replace("q0 = [0.0, -1.2, 1.8, -2.2, -1.57, 0.0]",
                                                         "q0 = [0.0, -1.2, 1.8, -2.2, -1.57, 0.0, 0.0]"),
                                            "arms[1].q0", [0.0, -1.2, 1.8, -2.2, -1.57, 0.0, 0.0]),
    "negative mass": (BEAM.replace("mass = 1.75", "mass = -1.0"), "object.mass", -1.0),
    "inertia not PD": (BEAM.replace("inertia = [0.146, 0.0001, 0.146]", "inertia = [0.146, -0.1, 0.146]"),
                       "object.inertia", [0.146, -0.1, 0.146]),
    "triangle inequality": (BEAM.replace("inertia = [0.146, 0.0001, 0.146]", "inertia = [0.1, 0.01, 0.5]"),
                            "object.inertia", [0.1, 0.01, 0.5]),
    "unreachable": (BEAM.replace("pose = { xyz = [0.5, 0.0, 0.45]", "pose = { xyz = [0.5, 0.0, 2.5]"),
                    "arms[0].grasp", None),
    "base twice": (BEAM.replace("base = {", "urdf_base = { xyz = [0, 0, 0] }\nbase = {", 1), "arms[0].base", None),
    "wrong type": (BEAM.replace('robot = "panda"', "robot = 5", 1), "arms[0].robot", 5),
    "not toml": ("name = [", "<file>", None),
    "q0 NaN": (BEAM.replace("q0 = [0.0, 0.3,", "q0 = [nan, 0.3,", 1), "arms[0].q0",
               [float("nan"), 0.3, 0.0, -1.8, 0.0, 2.1, 0.8]),
    "q0 outside the joint limits": (BEAM.replace("q0 = [0.0, 0.3,", "q0 = [0.0, 3.0,", 1), "arms[0].q0",
                                    [0.0, 3.0, 0.0, -1.8, 0.0, 2.1, 0.8]),
    "infinite mass": (BEAM.replace("mass = 1.75", "mass = inf"), "object.mass", float("inf")),
    "NaN inertia": (BEAM.replace("inertia = [0.146, 0.0001, 0.146]", "inertia = [0.146, nan, 0.146]"),
                    "object.inertia", [0.146, float("nan"), 0.146]),
    "negative box": (BEAM.replace("box = [0.03, 1.0, 0.03]", "box = [-0.03, 1.0, 0.03]"), "object.box",
                     [-0.03, 1.0, 0.03]),
    "zero box": (BEAM.replace("box = [0.03, 1.0, 0.03]", "box = [0.03, 0.0, 0.03]"), "object.box", [0.03, 0.0, 0.03]),
    "infinite pose": (BEAM.replace("xyz = [0.5, 0.0, 0.45]", "xyz = [0.5, inf, 0.45]"), "object.pose.xyz",
                      [0.5, float("inf"), 0.45]),
    "gravity of 100 g": (BEAM.replace("[object]", "gravity = [0.0, 0.0, -981.0]\n[object]"), "gravity",
                         [0.0, 0.0, -981.0]),
    "NaN gravity": (BEAM.replace("[object]", "gravity = [0.0, nan, -9.81]\n[object]"), "gravity",
                    [0.0, float("nan"), -9.81]),
    "an arm that is not a table": (BEAM.split("[[arms]]")[0].replace("[object]", "arms = [1]\n[object]"),
                                   "arms[0]", 1),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_file_error_names_file_key_and_value(tmp_path, case):
    text, key, value = BAD_CASES[case]
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert (err.value.path, err.value.key) == (str(path), key)
    np.testing.assert_equal(err.value.value, value)     # NaN == NaN here


UNKNOWN_KEYS = {                                 # misspelling, where, the key meant
    "gravty": (BEAM.replace("[object]", "gravty = [0.0, 0.0, -9.81]\n[object]"), "gravty", "gravity"),
    "mas": (BEAM.replace("mass = 1.75", "mas = 1.75"), "object.mas", "object.mass"),
    "bse": (BEAM.replace("base = {", "bse = {", 1), "arms[0].bse", "arms[0].base"),
    "rpz": (BEAM.replace("rpy = [0.0, 0.0, 0.0] }", "rpz = [0.0, 0.0, 0.0] }", 1), "object.pose.rpz",
            "object.pose.rpy"),
    "q_0": (BEAM.replace("q0 = [", "q_0 = [", 1), "arms[0].q_0", "arms[0].q0"),
}


@pytest.mark.parametrize("case", sorted(UNKNOWN_KEYS))
def test_unknown_key_names_the_file_the_key_and_the_closest_known_key(tmp_path, case):
    text, key, closest = UNKNOWN_KEYS[case]
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert (err.value.path, err.value.key, err.value.closest) == (str(path), key, closest)


def test_docs_scenarios_md_documents_every_key():
    doc = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    for table, keys in KEYS.items():
        missing = [k for k in keys if f"| `{k}` |" not in doc]
        assert not missing, f"docs/scenarios.md lacks a row for the {table or 'top-level'} keys {missing}"


def test_a_binary_file_is_a_scenario_error_naming_it(tmp_path):
    path = tmp_path / "image.toml"
    path.write_bytes(bytes(range(256)))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert (err.value.path, err.value.key) == (str(path), "<file>")


def test_a_shipped_name_loads_the_shipped_file(systems):
    system = load_scenario("dual_panda_beam")
    assert Path(system.scenario_source).name == "dual_panda_beam.toml"
    assert system.scenario_text == BEAM and system.robots == ["panda", "panda"]
    assert all(np.allclose(a, b) for a, b in zip(system.q0, systems["dual_panda_beam"].q0))


def test_shipped_scenarios_are_the_files_in_robots():
    assert set(shipped_scenarios()) == {p.stem for p in (ROOT / "robots").glob("*.toml")}
    for name, path in shipped_scenarios().items():
        assert path.read_bytes() == (ROOT / "robots" / f"{name}.toml").read_bytes(), name


def test_an_unknown_name_lists_the_shipped_ones(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError, match="dual_panda_beam"):
        load_scenario("dual_panda_bean")


def test_a_relative_path_is_read_from_the_folder_given(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mine.toml").write_text(BEAM)
    assert scenario_path("mine.toml", relative_to=tmp_path / "sub") == tmp_path / "sub" / "mine.toml"
    with pytest.raises(FileNotFoundError, match="mine.toml does not exist"):
        scenario_path("mine.toml")                                    # not in the working directory
    assert scenario_path("dual_panda_beam", relative_to=tmp_path / "sub") == shipped_scenarios()["dual_panda_beam"]


def test_missing_file_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.toml does not exist"):
        load_scenario(tmp_path / "nope.toml")
