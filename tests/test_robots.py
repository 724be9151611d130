"""The robot registry: every arm loads as a fixed-base, nq = nv model whose base and end effector
are where its URDF puts them.

Independent references: the URDF text itself (joint origins composed with scipy's rotations
from the root link to the mount) and Pinocchio's model of the *full* URDF (every joint, the
Kinova's continuous joints as (cos, sin) pairs), against which the reduced arm's EE pose and
joint-space inertia are compared at random configurations.
"""

import re
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from coop_pin.cli import main
from coop_pin.model import robots
from coop_pin.model.errors import InputError

NEW_ARMS = {"tiago_left": 7, "tiago_right": 7, "ur5": 6, "j2s6s200": 6, "talos_left": 7, "talos_right": 7,
            "pr2_left": 7, "pr2_right": 7, "pr2_left_torso": 8, "tiago_pro_left": 7, "tiago_pro_right": 7,
            "z1": 6, "so100": 5}
POSE_TOL = 1e-12          # m and rad (entries of the homogeneous matrix)
INERTIA_TOL = 1e-12       # kg m^2


def _urdf_origin(joint) -> np.ndarray:
    """4x4 of a URDF joint's <origin>: translation xyz, fixed-axis roll-pitch-yaw."""
    o = joint.find("origin")
    xyz = [float(x) for x in o.get("xyz", "0 0 0").split()] if o is not None else [0.0] * 3
    rpy = [float(x) for x in o.get("rpy", "0 0 0").split()] if o is not None else [0.0] * 3
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = Rotation.from_euler("xyz", rpy).as_matrix(), xyz
    return T


def _joint_frame_at_zero(urdf, joint_name: str) -> np.ndarray:
    """Frame of ``joint_name`` in the URDF root at zero joint values, from the URDF text alone."""
    joints = {j.get("name"): j for j in ET.parse(urdf).getroot().findall("joint")}
    by_child = {j.find("child").get("link"): j for j in joints.values()}
    T, joint = _urdf_origin(joints[joint_name]), joints[joint_name]
    while joint.find("parent").get("link") in by_child:
        joint = by_child[joint.find("parent").get("link")]
        T = _urdf_origin(joint) @ T
    return T


def _full_configuration(full: pin.Model, arm_joints, q) -> np.ndarray:
    """The full URDF model's configuration with the arm joints at ``q`` (continuous joints as
    (cos, sin)) and every other joint at neutral."""
    q_full = pin.neutral(full)
    for name, qk in zip(arm_joints, q):
        jm = full.joints[full.getJointId(name)]
        q_full[jm.idx_q:jm.idx_q + jm.nq] = [np.cos(qk), np.sin(qk)] if jm.nq == 2 else [qk]
    return q_full


@pytest.mark.parametrize("name", sorted(NEW_ARMS))
def test_new_arm_loads_as_a_fixed_base_vector_space_model(name):
    spec = robots.spec(name)
    model = robots.load_robot(name).model
    assert model.nq == model.nv == NEW_ARMS[name] == len(spec.arm_joints)
    assert list(model.names)[1:] == list(spec.arm_joints)
    assert model.existFrame(spec.ee_frame)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi), f"{name}: limits {lo}, {hi}"
    assert model.frames[0].placement.isIdentity(), "the universe frame is the base frame"


@pytest.mark.parametrize("name", sorted(NEW_ARMS))
def test_reduced_arm_matches_the_full_urdf_model(name):
    """urdfMbase * baseMee(q) of the reduced arm is the full model's EE pose, and its inertia is the
    full model's arm block, at random q within the limits (the Kinova's continuous joints too)."""
    spec, loaded = robots.spec(name), robots.load_robot(name)
    model, data = loaded.model, loaded.model.createData()
    full = pin.buildModelFromUrdf(str(robots.urdf_path(name)))
    full_data = full.createData()
    idx_v = [full.joints[full.getJointId(j)].idx_v for j in spec.arm_joints]
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        q_full = _full_configuration(full, spec.arm_joints, q)
        pin.framesForwardKinematics(model, data, q)
        pin.framesForwardKinematics(full, full_data, q_full)
        urdf_M_ee = loaded.urdf_M_base * data.oMf[model.getFrameId(spec.ee_frame)]
        full_ee = full.getFrameId(spec.ee_frame, pin.BODY)   # the SO-100's "gripper" also names a joint
        err = np.abs(urdf_M_ee.homogeneous - full_data.oMf[full_ee].homogeneous).max()
        assert err < POSE_TOL, f"{name}: EE pose differs from the full model by {err:.2e}"
        M, M_full = pin.crba(model, data, q), pin.crba(full, full_data, q_full)
        dM = np.abs(np.triu(M) - np.triu(M_full[np.ix_(idx_v, idx_v)])).max()
        assert dM < INERTIA_TOL, f"{name}: joint inertia differs from the full model's arm block by {dM:.2e}"


@pytest.mark.parametrize("side", ["left", "right"])
def test_tiago_base_is_joint_one_at_zero(side):
    """TIAGo has no mount link: the base is arm joint 1's frame with the torso at 0, as the URDF's
    origins compose; joint 1 sits at the base origin. The left base's z axis points down."""
    name = f"tiago_{side}"
    loaded = robots.load_robot(name)
    expected = _joint_frame_at_zero(robots.urdf_path(name), f"arm_{side}_1_joint")
    assert np.abs(loaded.urdf_M_base.homogeneous - expected).max() < POSE_TOL
    assert loaded.model.jointPlacements[1].isIdentity(POSE_TOL), "joint 1 must sit at the base origin"
    assert np.allclose(robots.mount_placement(name).homogeneous, expected, atol=POSE_TOL)
    if side == "left":
        assert np.allclose(loaded.urdf_M_base.rotation, Rotation.from_euler("xyz", [np.pi, 0, np.pi / 2]).as_matrix())


def test_kinova_continuous_joints_load_as_revolute_with_their_urdf_limits():
    model = robots.load_robot("j2s6s200").model
    full = pin.buildModelFromUrdf(str(robots.urdf_path("j2s6s200")))
    continuous = [j for j in robots.spec("j2s6s200").arm_joints if full.joints[full.getJointId(j)].nq == 2]
    assert continuous == [f"j2s6s200_joint_{i}" for i in (1, 4, 6)]
    for j in continuous:
        k = model.joints[model.getJointId(j)].idx_q
        assert model.joints[model.getJointId(j)].nq == 1
        assert np.isclose(model.lowerPositionLimit[k], -2 * np.pi), j
        assert np.isclose(model.upperPositionLimit[k], 2 * np.pi), j


def test_continuous_joint_without_limits_gets_two_pi(tmp_path):
    urdf = tmp_path / "wheel.urdf"
    urdf.write_text(_URDF.format(joint='type="continuous"', limit=""))
    model = robots.load_arm_model(urdf, ("j1",)).model
    assert model.nq == model.nv == 1
    assert model.lowerPositionLimit[0] == -robots.CONTINUOUS_LIMIT == -2 * np.pi
    assert model.upperPositionLimit[0] == robots.CONTINUOUS_LIMIT


def test_a_joint_with_nq_not_nv_is_refused(tmp_path):
    urdf = tmp_path / "planar.urdf"
    urdf.write_text(_URDF.format(joint='type="planar"', limit=""))
    with pytest.raises(InputError) as err:
        robots.load_arm_model(urdf, ("j1",))
    assert err.value.name == "arm_joints" and err.value.value == ["j1"]


def test_the_so100_jaw_locks_by_its_urdf_name():
    """The SO-100's jaw joint ``gripper`` shares its name with a link, so the loader renames it;
    ``locked = { gripper = v }`` still sets it: the reduced arm's COM at neutral equals the full
    URDF model's with the jaw at v (and the jaw's 0.3 rad moves it). The loader's own name is refused
    with a message naming the URDF's."""
    urdf, spec = robots.urdf_path("so100"), robots.spec("so100")
    full = pin.buildModelFromUrdf(str(urdf))
    com = {}
    for v in (0.0, 0.3):
        arm = robots.load_arm_model(urdf, spec.arm_joints, locked={"gripper": v}).model
        q = pin.neutral(full)
        q[full.joints[full.getJointId("gripper")].idx_q] = v
        com[v] = pin.centerOfMass(arm, arm.createData(), pin.neutral(arm))
        assert np.allclose(com[v], pin.centerOfMass(full, full.createData(), q), atol=1e-12)
    assert np.linalg.norm(com[0.3] - com[0.0]) > 1e-4
    with pytest.raises(InputError, match=r"named as the URDF names it: gripper$") as e:
        robots.load_arm_model(urdf, spec.arm_joints, locked={"gripper_locked": 0.3})
    assert e.value.name == "locked" and e.value.value == "gripper_locked"


def test_unknown_robot_and_joint_name_the_value():
    with pytest.raises(InputError) as err:
        robots.spec("ur42")
    assert err.value.name == "robot" and err.value.value == "ur42"
    assert all(name in err.value.expected for name in robots.ROBOTS)
    with pytest.raises(InputError) as err:
        robots.load_arm_model(robots.urdf_path("panda"), ("panda_joint1", "nope"))
    assert err.value.name == "arm_joints" and err.value.value == "nope"
    with pytest.raises(InputError) as err:
        robots.load_arm_model(robots.urdf_path("panda"), ("panda_joint1",), mount_frame="nowhere")
    assert err.value.name == "mount_frame" and err.value.value == "nowhere"


def test_robots_command_lists_every_arm_with_its_joint_count(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name, spec in robots.ROBOTS.items():
        row = re.search(rf"^{name}\s+{len(spec.arm_joints)}\s+{spec.ee_frame}\s.*\n\s+position (.*)\n", out, re.M)
        assert row, f"{name}:\n{out}"
        ranges = [tuple(map(float, r)) for r in re.findall(r"\[(\S+), (\S+)\]", row.group(1))]
        assert len(ranges) == len(spec.arm_joints) and all(lo < hi for lo, hi in ranges), f"{name}: {row.group(1)}"


_URDF = """<robot name="one_joint">
  <link name="base"/>
  <link name="tip"><inertial><mass value="1.0"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/>
  </inertial></link>
  <joint name="j1" {joint}><parent link="base"/><child link="tip"/><axis xyz="0 0 1"/>{limit}</joint>
</robot>
"""
