"""Arms from any URDF, written by the tests (tests/urdf_arms.py): through a scenario file, the
dynamics (gauss = kkt = pinocchio), Lemma 3's compiled terms, the CLI (check-arm, inspect,
simulate's closed loop, play, export-mjcf), a campaign, and the refusals, each naming the joint
or key."""

from __future__ import annotations

import hashlib
import shutil

import numpy as np
import pinocchio as pin
import pytest

import urdf_arms
from coop_pin import load_scenario
from coop_pin.cli import main
from coop_pin.dynamics import constrained_dynamics
from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError, ScenarioError
from coop_pin.model.robots import CONTINUOUS_LIMIT
from coop_pin.robust.sweep import sobol_points
from test_compiled_lemma3 import estimates, needs_core, sweep_set, worst_errors
from test_dynamics import TOL_KKT, TOL_PIN, random_states, rel

CLOSURE_TOL = 1e-10     # m and rad: the closed chain of a loaded scenario (IK tolerance 1e-12)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A folder with own_pair.toml and its two URDFs (seven.urdf, six.urdf)."""
    path = tmp_path_factory.mktemp("own")
    urdf_arms.pair_scenario(path)
    return path


@pytest.fixture(scope="module")
def pair(folder):
    return load_scenario(folder / "own_pair.toml")


def scenario_with(folder, **replace) -> str:
    """own_pair.toml's text with ``old=new`` replacements (keys are the text's lines' starts)."""
    text = (folder / "own_pair.toml").read_text()
    for old, new in replace.values():
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


def test_a_scenario_loads_urdf_arms_and_records_each_files_sha256(folder, pair):
    assert [arm.nv for arm in pair.arms] == [7, 6] and pair.robots == ["seven", "six"]
    assert pair.closure_residual(pair.q0, pair.object_pose0).max() <= CLOSURE_TOL
    for record, name in zip(pair.urdfs, ("seven.urdf", "six.urdf")):
        assert record == {"path": name, "sha256": hashlib.sha256((folder / name).read_bytes()).hexdigest()}


def test_a_continuous_joint_loads_as_revolute_within_two_pi(pair):
    six = pair.arms[1]
    assert six.nq == six.nv == 6
    assert six.lower[5] == -CONTINUOUS_LIMIT and six.upper[5] == CONTINUOUS_LIMIT
    assert np.all(six.upper[:5] == 2.8), "the other joints keep their URDF limits"


def test_a_locked_joint_sits_at_its_stated_value(folder):
    """finger1 (0.05 kg, prismatic along +y) locked at 1 cm moves the COM of joint 7's body
    (link7 0.4 kg + two fingers) by 0.05 * 0.01 / 0.5 = 1 mm along y."""
    joints = [f"j{k}" for k in range(1, 8)]
    at = {v: Arm.from_urdf(folder / "seven.urdf", joints, "tool", locked={"finger1": v}) for v in (0.0, 0.01)}
    com = {v: arm.model.inertias[7].lever for v, arm in at.items()}
    assert np.isclose(at[0.0].model.inertias[7].mass, 0.5)
    assert np.allclose(com[0.01] - com[0.0], [0.0, 0.05 * 0.01 / 0.5, 0.0], atol=1e-12)


def test_gauss_kkt_and_pinocchio_agree_on_urdf_arms(pair):
    """On consistent random states; torques up to 20 N m (the continuous joint has no effort limit)."""
    rng = np.random.default_rng(4)
    for q, v, _ in random_states(pair, 4, seed=3):
        tau = [rng.uniform(-20.0, 20.0, arm.nv) for arm in pair.arms]
        ref = constrained_dynamics(pair, q, v, tau, method="gauss")
        for method, tol in (("kkt", TOL_KKT), ("pinocchio", TOL_PIN)):
            other = constrained_dynamics(pair, q, v, tau, method=method)
            assert rel(other.wrenches, ref.wrenches) <= tol, f"wrenches gauss vs {method}"
            assert rel(np.concatenate(other.ddq), np.concatenate(ref.ddq)) <= tol, f"ddq gauss vs {method}"


def test_check_arm_prints_limits_masses_chain_and_conditioning(folder, capsys):
    assert main(["check-arm", str(folder / "seven.urdf"), "--joints", *[f"j{k}" for k in range(1, 8)],
                 "--ee", "tool", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "7 joints, moving mass 11.8 kg" in out, "3 + 2.5 + 2 + 1.8 + 1.2 + 0.8 + 0.4 + 2 x 0.05 fingers"
    assert "EE chain: base -> j1 -> j2 -> j3 -> j4 -> j5 -> j6 -> j7 -> tool" in out
    assert "sigma_min(J) over 20 samples" in out and "cond(M^Lambda)" in out and "0 problem(s) found" in out


def test_check_arm_lists_every_problem_one_line_each(tmp_path, capsys):
    text = urdf_arms.arm_urdf("flawed", urdf_arms.SIX, continuous=(1,), no_limits=(3,), massless=(6,))
    path = urdf_arms.write(tmp_path, "flawed", text)
    assert main(["check-arm", str(path), "--joints", *[f"j{k}" for k in range(1, 7)], "--ee", "tool",
                 "--samples", "10"]) == 1
    problems = [line for line in capsys.readouterr().out.splitlines() if "problem:" in line]
    assert len(problems) == 4, problems
    assert "'j6' moves a body of zero mass" in problems[0]
    assert "'j1' has no lower, upper, velocity, effort limit" in problems[1]
    assert "'j3' has no velocity, effort limit" in problems[2]
    assert "Lambda(q) is singular" in problems[3], "j6 moves nothing: a zero row and column of Lambda"


def test_check_arm_reports_an_ee_frame_upstream_of_the_last_joint(folder, capsys):
    assert main(["check-arm", str(folder / "six.urdf"), "--joints", *[f"j{k}" for k in range(1, 7)],
                 "--ee", "link4", "--samples", "5"]) == 1
    out = capsys.readouterr().out
    assert "EE chain: base -> j1 -> j2 -> j3 -> j4 -> link4" in out
    assert "problem: ee_frame 'link4' is not a frame downstream of the last arm joint 'j6'" in out, out


@pytest.mark.parametrize("joints, ee, key, named", [
    (["j1", "j2", "j3", "j4", "j5", "j6", "j7"], "link5", "ee_frame", "link5"),    # EE not downstream of j7
    (["j1", "j3", "j2", "j4", "j5", "j6", "j7"], "tool", "joints", "j2"),           # not root to tip
    (["j1", "j2", "j3", "j4", "j5", "j6", "j7", "finger2"], "tool", "joints", "finger2"),   # a mimic joint
    (["j1", "j2", "j3", "j4", "j5", "j6", "j7", "finger1"], "tool", "ee_frame", "tool"),  # a branch off the EE
])
def test_a_urdf_arm_that_is_not_one_serial_chain_names_the_joint(folder, joints, ee, key, named):
    joint_list = ", ".join(f'"{j}"' for j in joints)
    text = scenario_with(folder, joints=('joints = ["j1", "j2", "j3", "j4", "j5", "j6", "j7"]',
                                         f"joints = [{joint_list}]"), ee=('ee_frame = "tool"', f'ee_frame = "{ee}"'),
                         locked=("locked = { finger1 = 0.01 }\n", ""))
    path = folder / f"bad_{key}_{named}.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.key == f"arms[0].{key}" and err.value.value == named, str(err.value)


def test_a_mimic_arm_joint_is_refused_by_the_loader(tmp_path):
    path = urdf_arms.write(tmp_path, "mimic", urdf_arms.arm_urdf("mimic", urdf_arms.SEVEN, mimic=7))
    with pytest.raises(InputError) as err:
        Arm.from_urdf(path, [f"j{k}" for k in range(1, 8)], "tool")
    assert err.value.name == "arm_joints" and err.value.value == "j7"


def test_a_urdf_urdfdom_refuses_is_one_error_line_with_its_reason(folder, tmp_path, capfd):
    """urdfdom writes its own "Error:" lines on the C-level stderr; the user sees coop-pin's one line,
    which carries urdfdom's reason (here a joint whose child link is missing)."""
    broken = (folder / "six.urdf").read_text().replace('<child link="link6"/>', '<child link="nowhere"/>')
    path = urdf_arms.write(tmp_path, "broken", broken)
    joints = [f"j{k}" for k in range(1, 7)]
    assert main(["check-arm", str(path), "--joints", *joints, "--ee", "tool"]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and err.startswith("coop-pin check-arm: error: urdf = "), err
    assert "child link [nowhere] of joint [j6] not found" in err, err


@pytest.mark.parametrize("replace, key", [
    (('urdf = "six.urdf"', 'robot = "ur5"\nurdf = "six.urdf"'), "arms[1].robot"),
    (('urdf = "six.urdf"', 'urdf = "nowhere.urdf"'), "arms[1].urdf"),
    (("locked = { finger1 = 0.01 }", "locked = { j3 = 0.01 }"), "arms[0].locked"),
    (("locked = { finger1 = 0.01 }", "locked = { finger1 = nan }"), "arms[0].locked"),
    (('urdf = "six.urdf"', 'urdf = "six.urdf"\npackage_dirs = [3]'), "arms[1].package_dirs"),
])
def test_bad_urdf_keys_name_the_key(folder, replace, key):
    path = folder / "bad_keys.toml"
    path.write_text(scenario_with(folder, one=replace))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.key == key, str(err.value)


def test_closed_loop_playback_and_a_changed_urdf(folder, tmp_path, capsys):
    """simulate's closed loop records the URDFs' SHA-256; play finds the files beside the
    scenario, or in --package-dir once moved, and refuses one that changed."""
    work = tmp_path / "work"
    shutil.copytree(folder, work)
    traj = tmp_path / "own.npz"
    assert main(["simulate", str(work / "own_pair.toml"), "--task", "lift", "--duration", "0.2",
                 "--out", str(traj)]) == 0, capsys.readouterr().err
    assert main(["play", str(traj), "--html", str(tmp_path / "a.html")]) == 0, capsys.readouterr().err
    moved = tmp_path / "moved"
    work.rename(moved)
    assert main(["play", str(traj), "--html", str(tmp_path / "b.html")]) == 2
    assert "arms[0].urdf: no such file" in capsys.readouterr().err
    assert main(["play", str(traj), "--html", str(tmp_path / "b.html"), "--package-dir", str(moved)]) == 0
    capsys.readouterr()
    seven = moved / "seven.urdf"
    seven.write_text(seven.read_text().replace('mass value="0.4"', 'mass value="0.5"'))
    assert main(["play", str(traj), "--html", str(tmp_path / "c.html"), "--package-dir", str(moved)]) == 2
    err = capsys.readouterr().err
    assert "arms[0].urdf" in err and "changed since it was recorded" in err, err
    assert main(["play", str(traj), "--html", str(tmp_path / "c.html"), "--scenario",
                 str(moved / "own_pair.toml")]) == 2
    assert "the URDF files the trajectory was recorded with" in capsys.readouterr().err


def test_inspect_and_mujoco_export_of_urdf_arms(folder, tmp_path, capsys):
    pytest.importorskip("mujoco")
    assert main(["inspect", str(folder / "own_pair.toml")]) == 0
    assert "arm 0 seven" in capsys.readouterr().out
    out = tmp_path / "own.xml"
    assert main(["export-mjcf", str(folder / "own_pair.toml"), str(out)]) == 0, capsys.readouterr().err
    assert "2 arms, nq 20, nv 19, 2 welds" in capsys.readouterr().out, "7 + 6 joints, the object's free joint"


def test_a_urdf_arm_at_its_urdf_root_and_mount(folder, pair):
    """``urdf_base`` with ``mount_frame = "link1"``'s parent (the root) is ``base``: the same arm."""
    text = scenario_with(folder, b=("base = { xyz = [0.0, 0.55, 0.0] }", "urdf_base = { xyz = [0.0, 0.55, 0.0] }"),
                         m=('urdf = "six.urdf"', 'urdf = "six.urdf"\nmount_frame = "base_link"'))
    path = folder / "rooted.toml"
    path.write_text(text)
    system = load_scenario(path)
    assert system.arms[1].base.isApprox(pin.SE3(np.eye(3), np.array([0.0, 0.55, 0.0])), 1e-14)
    assert np.allclose(system.q0[1], pair.q0[1], atol=1e-9)


def test_a_campaign_on_urdf_arms_refuses_a_urdf_changed_after_the_spec(folder, tmp_path):
    from coop_pin.experiments.campaigns import job_params, read_spec, run_campaign, run_job
    from coop_pin.experiments.campaigns.spec import _scenario_system

    work = tmp_path / "cell"
    shutil.copytree(folder, work)
    (tmp_path / "c.toml").write_text(f'[campaign]\nname = "own"\nkind = "closed_loop"\n[closed_loop]\n'
                                     f'scenario = "{work / "own_pair.toml"}"\nduration = 0.02\nmotion_time = 0.02\n')
    spec = read_spec(tmp_path / "c.toml")
    six = hashlib.sha256((work / "six.urdf").read_bytes()).hexdigest()
    assert spec.settings["urdf_sha256"][1] == six
    run = run_campaign(spec, tmp_path / "s.zarr", workers=0)
    assert run.computed == [0] and run.failed == []
    (work / "six.urdf").write_text((work / "six.urdf").read_text().replace('mass value="0.3"', 'mass value="0.4"'))
    _scenario_system.cache_clear()                  # as in a fresh worker process
    with pytest.raises(ScenarioError) as err:
        run_job("closed_loop", job_params(spec, 0))
    assert err.value.key == "arms[1].urdf"


@needs_core
def test_lemma3_terms_of_a_urdf_arm_by_the_kernel_match_the_reference(folder):
    """The sweep's compiled terms on the 7-DoF URDF arm, every estimate design (test_compiled_lemma3's check)."""
    arm = Arm.from_urdf(folder / "seven.urdf", [f"j{k}" for k in range(1, 8)], "tool")
    uset = sweep_set(arm)
    x = sobol_points(uset.dim, 0, 64, seed=1)
    for est in estimates(arm, uset):
        worst = worst_errors(uset, est, x)
        assert max(worst.values()) <= 1.0, f"{est.name}: kernel vs reference, error / backward-error bound {worst}"


def test_package_meshes_are_found_in_the_scenarios_package_dirs(folder, tmp_path):
    """A package:// mesh (an STL box written by trimesh) found through ``package_dirs`` and a mesh
    relative to the URDF's folder, drawn by the playback's visual model and the MuJoCo export."""
    trimesh = pytest.importorskip("trimesh")
    pytest.importorskip("mujoco")
    from coop_pin.interop.mujoco import compile_export

    meshes = tmp_path / "pkg" / "own_description" / "meshes"
    meshes.mkdir(parents=True)
    trimesh.creation.box((0.05, 0.05, 0.05)).export(meshes / "tip.stl")
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box((0.06, 0.06, 0.08)).export(tmp_path / "meshes" / "wrist.stl")
    seven = urdf_arms.arm_urdf("seven", urdf_arms.SEVEN, gripper=True).replace(
        '<box size="0.05 0.05 0.05"/>', '<mesh filename="package://own_description/meshes/tip.stl"/>').replace(
        '<box size="0.06 0.06 0.08"/>', '<mesh filename="meshes/wrist.stl"/>')
    urdf_arms.write(tmp_path, "seven", seven)
    shutil.copy(folder / "six.urdf", tmp_path)
    text = scenario_with(folder, p=('urdf = "seven.urdf"', 'urdf = "seven.urdf"\npackage_dirs = ["pkg"]'))
    (tmp_path / "meshed.toml").write_text(text)
    system = load_scenario(tmp_path / "meshed.toml")
    paths = [g.meshPath for g in system.arms[0].visual_model().geometryObjects]
    assert str(meshes / "tip.stl") in paths and str(tmp_path / "meshes" / "wrist.stl") in paths, paths
    xml = compile_export(system).xml
    assert xml.count("<mesh ") == 2, "the two meshes, passed to MuJoCo as vertices and faces"


def test_bounds_sweeps_a_scenario_arm_and_refuses_one_without_velocity_limits(folder, tmp_path, capfd):
    """``coop-pin bounds --scenario FILE --arm I``: the six-joint arm's continuous wrist has no
    velocity limit, refused in one line (naming the joint and the key) before any work; with
    ``velocity_limits`` the sweep runs on the arm as the scenario mounts it (the in-memory sweep's
    sampled suprema) and the spec records the scenario's and URDFs' SHA-256."""
    import json

    from coop_pin.experiments.campaigns.store import ATTR, open_store
    from coop_pin.robust import nominal_estimate
    from coop_pin.robust.sweep import UncertainSet, sweep_bounds

    work = tmp_path / "cell"
    shutil.copytree(folder, work)
    scenario, out = work / "own_pair.toml", tmp_path / "s.zarr"
    sweep = ["bounds", "--scenario", str(scenario), "--arm", "1", "--samples", "64", "--chunk", "64", "--workers", "0",
             "--starts", "2", "--hops", "0", "--payload", "0:1", "--out", str(out)]
    assert main(sweep) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and "velocity_limit = ['j6']" in err and "velocity_limits = { j6 = 2.0 }" in err, err
    assert not out.exists()
    scenario.write_text(scenario_with(work, six=('joints = ["j1", "j2", "j3", "j4", "j5", "j6"]',
                                                 'joints = ["j1", "j2", "j3", "j4", "j5", "j6"]\n'
                                                 'velocity_limits = { j6 = 3.0 }')))
    assert main(sweep) == 0
    assert "arm 1 of own_pair.toml" in capfd.readouterr().out
    arm = load_scenario(scenario).arms[1]
    assert arm.velocity_limit[5] == 3.0 and np.all(arm.velocity_limit[:5] == 2.0)
    memory = sweep_bounds(UncertainSet(arm, (0.0, 1.0), (0.0, 0.0, 0.05), 0.1), nominal_estimate(arm), 64,
                          n_starts=1, hops=0)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["alpha"]["sampled"] == memory.alpha.sampled and summary["phi"]["sampled"] == memory.phi.sampled
    settings = open_store(out, mode="r").attrs[ATTR]["spec"]["settings"]
    digests = [hashlib.sha256((work / f).read_bytes()).hexdigest() for f in ("seven.urdf", "six.urdf")]
    assert settings["urdf_sha256"] == digests and settings["arm"] == 1 and "robot" not in settings


def test_a_lemma3_campaign_on_a_scenario_arm_refuses_a_changed_urdf(folder, tmp_path):
    from coop_pin.experiments.campaigns import job_params, read_spec, run_job
    from coop_pin.experiments.campaigns.lemma3_chunks import lemma3_setup
    from coop_pin.experiments.campaigns.spec import _scenario_system

    work = tmp_path / "cell"
    shutil.copytree(folder, work)
    (tmp_path / "c.toml").write_text(f'[campaign]\nkind = "lemma3"\n[lemma3]\nscenario = "{work / "own_pair.toml"}"\n'
                                     'arm = 0\nsamples = 16\nchunk = 16\ntop_k = 1\n')
    spec = read_spec(tmp_path / "c.toml")
    assert spec.settings["urdf_sha256"][0] == hashlib.sha256((work / "seven.urdf").read_bytes()).hexdigest()
    (work / "seven.urdf").write_text((work / "seven.urdf").read_text().replace('mass value="0.4"', 'mass value="0.5"'))
    _scenario_system.cache_clear()                  # as in a fresh worker process
    lemma3_setup.cache_clear()
    with pytest.raises(ScenarioError) as err:
        run_job("lemma3", job_params(spec, 0))
    assert err.value.key == "arms[0].urdf"


@pytest.mark.parametrize("table, key", [
    ('robot = "panda"\nscenario = "own_pair.toml"', "lemma3.robot"),
    ('scenario = "own_pair.toml"\narm = 2', "lemma3.arm"),
    ('robot = "panda"\narm = 0', "lemma3.arm"),
])
def test_a_lemma3_spec_takes_one_arm(folder, table, key):
    from coop_pin.experiments.campaigns import read_spec

    path = folder / "bad_lemma3.toml"
    path.write_text(f'[campaign]\nkind = "lemma3"\n[lemma3]\n{table}\nsamples = 16\n')
    with pytest.raises(ScenarioError) as err:
        read_spec(path)
    assert err.value.key == key


def test_velocity_limits_name_an_arm_joint_and_a_positive_value(folder):
    for limits, key in (("{ j9 = 1.0 }", "arms[1].velocity_limits.j9"), ("{ j6 = 0.0 }", "arms[1].velocity_limits.j6"),
                        ("{ universe = 1.0 }", "arms[1].velocity_limits.universe")):
        path = folder / "bad_limits.toml"
        text = scenario_with(folder, six=('urdf = "six.urdf"', f'urdf = "six.urdf"\nvelocity_limits = {limits}'))
        path.write_text(text)
        with pytest.raises(ScenarioError) as err:
            load_scenario(path)
        assert err.value.key == key, str(err.value)
