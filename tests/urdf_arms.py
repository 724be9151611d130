"""URDF arms written by the tests, unlike any registered arm: a 7-DoF arm with offset elbows, a
6-DoF arm whose wrist joint is continuous, and a gripper whose second finger mimics the first.

Each link is a solid box (its inertia in closed form), each joint a revolute joint with
position, velocity and torque limits unless a test asks for less. ``write`` puts the text in a
folder the test owns (tmp_path).
"""

from pathlib import Path

# (axis, parent-to-joint xyz in m, box of the link it moves: x, y, z in m, mass in kg)
SEVEN = [("0 0 1", "0 0 0.12", (0.10, 0.10, 0.20), 3.0),
         ("0 1 0", "0 0 0.20", (0.09, 0.09, 0.30), 2.5),
         ("0 0 1", "0.02 0 0.30", (0.08, 0.08, 0.20), 2.0),
         ("0 1 0", "0 0 0.20", (0.08, 0.08, 0.28), 1.8),
         ("0 0 1", "-0.02 0 0.28", (0.07, 0.07, 0.12), 1.2),
         ("0 1 0", "0 0 0.12", (0.06, 0.06, 0.08), 0.8),
         ("1 0 0", "0 0 0.08", (0.05, 0.05, 0.05), 0.4)]
SIX = [("0 0 1", "0 0 0.10", (0.10, 0.10, 0.15), 3.0),
       ("0 1 0", "0 0.08 0.10", (0.08, 0.08, 0.40), 2.5),
       ("0 1 0", "0 -0.06 0.40", (0.07, 0.07, 0.35), 1.8),
       ("0 1 0", "0 0.05 0.35", (0.06, 0.06, 0.08), 0.8),
       ("0 0 1", "0 0.06 0.04", (0.06, 0.06, 0.08), 0.7),
       ("0 1 0", "0 0.06 0.05", (0.05, 0.05, 0.05), 0.3)]
LIMIT = '<limit lower="-2.8" upper="2.8" velocity="2.0" effort="80.0"/>'
TOOL_Z = 0.06    # m: EE frame "tool" beyond the last joint, along the last link's z


def box_inertia(size, mass: float) -> str:
    """A URDF <inertial> of a solid box about its centre: I_xx = m (y^2 + z^2) / 12, ..."""
    x, y, z = size
    ixx, iyy, izz = (mass * (b * b + c * c) / 12.0 for b, c in ((y, z), (x, z), (x, y)))
    return (f'<inertial><origin xyz="0 0 {z / 2}"/><mass value="{mass}"/><inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" '
            f'izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/></inertial>')


def arm_urdf(name: str, links, continuous=(), no_limits=(), massless=(), mimic: int | None = None,
             gripper: bool = False) -> str:
    """A serial arm ``name`` of ``links`` (rows as SEVEN), joints ``j1``..``jn``, EE frame ``tool``.

    Parameters
    ----------
    continuous : joints (1-based) declared ``continuous`` without limits
    no_limits : joints whose velocity and effort limits are left out (lower/upper kept)
    massless : links given no <inertial> (Pinocchio: zero mass and inertia)
    mimic : a joint that mimics the one before it
    gripper : two locked fingers on the last link, the second mimicking the first
    """
    parts = [f'<robot name="{name}"><link name="base_link">{box_inertia((0.15, 0.15, 0.05), 5.0)}</link>']
    parent = "base_link"
    for k, (axis, xyz, size, mass) in enumerate(links, start=1):
        kind = "continuous" if k in continuous else "revolute"
        limit = "" if k in continuous else ('<limit lower="-2.8" upper="2.8"/>' if k in no_limits else LIMIT)
        follow = f'<mimic joint="j{k - 1}" multiplier="1"/>' if k == mimic else ""
        inertial = "" if k in massless else box_inertia(size, mass)
        parts.append(f'<link name="link{k}">{inertial}<visual><origin xyz="0 0 {size[2] / 2}"/><geometry><box '
                     f'size="{size[0]} {size[1]} {size[2]}"/></geometry></visual></link>'
                     f'<joint name="j{k}" type="{kind}"><parent link="{parent}"/><child link="link{k}"/>'
                     f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>{limit}{follow}</joint>')
        parent = f"link{k}"
    parts.append(f'<link name="tool"/><joint name="tool_joint" type="fixed"><parent link="{parent}"/>'
                 f'<child link="tool"/><origin xyz="0 0 {TOOL_Z}"/></joint>')
    if gripper:
        for f, sign in ((1, 1), (2, -1)):
            follow = '<mimic joint="finger1" multiplier="1"/>' if f == 2 else ""
            parts.append(f'<link name="finger{f}_link">{box_inertia((0.01, 0.01, 0.04), 0.05)}</link>'
                         f'<joint name="finger{f}" type="prismatic"><parent link="{parent}"/>'
                         f'<child link="finger{f}_link"/><origin xyz="0 {sign * 0.02} 0.02"/><axis xyz="0 {sign} 0"/>'
                         f'<limit lower="0" upper="0.04" velocity="0.1" effort="20"/>{follow}</joint>')
    return "\n".join(parts + ["</robot>"])


def write(folder: Path, name: str, text: str) -> Path:
    """``FOLDER/name.urdf`` holding ``text``."""
    path = Path(folder) / f"{name}.urdf"
    path.write_text(text, encoding="utf-8")
    return path


SCENARIO = '''# A 7-DoF and a 6-DoF arm from test-written URDFs hold a box between them.
name = "own_pair"

[object]
mass = 0.8
inertia = [0.004, 0.003, 0.004]
box = [0.1, 0.16, 0.1]
pose = {{ xyz = [0.0, 0.0, 0.55] }}

[[arms]]
urdf = "{seven}"
joints = ["j1", "j2", "j3", "j4", "j5", "j6", "j7"]
ee_frame = "tool"
locked = {{ finger1 = 0.01 }}
base = {{ xyz = [0.0, -0.55, 0.0] }}
grasp = {{ xyz = [0.0, -0.08, 0.0], rpy = [-1.5708, 0.0, 0.0] }}
q0 = [0.0, 1.0, 0.0, 1.0, 0.0, -0.4, 0.0]

[[arms]]
urdf = "{six}"
joints = ["j1", "j2", "j3", "j4", "j5", "j6"]
ee_frame = "tool"
base = {{ xyz = [0.0, 0.55, 0.0] }}
grasp = {{ xyz = [0.0, 0.08, 0.0], rpy = [1.5708, 0.0, 0.0] }}
q0 = [0.0, -0.8, -1.2, 0.4, 0.0, 0.0]
'''


def pair_scenario(folder: Path) -> Path:
    """``FOLDER/own_pair.toml`` with its two URDFs beside it (the 7-DoF with a mimic gripper, the
    6-DoF with a continuous wrist joint), relative paths."""
    write(folder, "seven", arm_urdf("seven", SEVEN, gripper=True))
    write(folder, "six", arm_urdf("six", SIX, continuous=(6,)))
    path = Path(folder) / "own_pair.toml"
    path.write_text(SCENARIO.format(seven="seven.urdf", six="six.urdf"), encoding="utf-8")
    return path
