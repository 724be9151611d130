"""coop_pin.viz without a server: scene placement, shared Baxter geometry, arrows, HTML export.

The recorded meshcat scene (OfflineWindow's tree of msgpack commands) is decoded and compared
with quantities computed independently: Pinocchio forward kinematics, the Panda URDF's TCP
offset, the input trajectory itself.
"""

from __future__ import annotations

import base64
import re
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import meshcat
import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from meshcat.servers.tree import find_node

from coop_pin import FileFormatError, InputError, Trajectory, load_scenario
from coop_pin.model import robots
from coop_pin.sim.simulator import simulate
from coop_pin.viz import (
    Ghost,
    OfflineWindow,
    SceneStyle,
    SystemScene,
    export_html,
    kinematic_trajectory,
    scene_geometry,
)
from coop_pin.viz import playback as pb

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
PLACE_TOL = 1e-9      # m, rad: recorded transforms vs. Pinocchio FK (pure float copies)
PANDA_TCP = 0.1034    # m, panda_hand -> panda_hand_tcp along hand z (panda.urdf)
COMMAND = re.compile(r'"data:application/octet-binary;base64,([^"]+)"')


@pytest.fixture(scope="module")
def panda():
    return load_scenario(ROBOTS / "dual_panda_beam.toml")


@pytest.fixture(scope="module")
def lift(panda):
    """Beam lifted 8 cm and yawed 0.1 rad over 5 samples, chain closed by IK."""
    poses = [panda.object_pose0 * pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, 0.1 * s), np.array([0.0, 0.0, 0.08 * s]))
             for s in np.linspace(0.0, 1.0, 5)]
    return kinematic_trajectory(panda, poses, dt=0.1)


def offline():
    window = OfflineWindow()
    return window, meshcat.Visualizer(window=window)


def node(window, path):
    return find_node(window.tree, ["meshcat"] + path.split("/"))


def transform(window, path) -> np.ndarray:
    return np.array(umsgpack.unpackb(node(window, path).transform)["matrix"]).reshape(4, 4).T


def properties(window, path) -> dict:
    return {p["property"]: p["value"] for p in map(umsgpack.unpackb, node(window, path).properties)}


def commands(html: str) -> list[dict]:
    return [umsgpack.unpackb(base64.b64decode(b)) for b in COMMAND.findall(html)]


# ---------------------------------------------------------------------------------------- scene
def test_every_mesh_is_placed_by_base_and_forward_kinematics(panda):
    """Drawn mesh placements equal ``base * bMg`` from forward kinematics of the registry's
    base-frame model and geometry (the arm's world-rooted copies are not used)."""
    window, vis = offline()
    SystemScene(panda, vis).display(panda.q0)
    loaded = robots.load_robot("panda", with_visuals=True)
    model, geom = loaded.model, loaded.visual_model
    for i, (arm, q) in enumerate(zip(panda.arms, panda.q0)):
        assert node(window, f"coop_pin/arm{i}").transform is None, "the base is in the model, not on the node"
        data, gdata = model.createData(), geom.createData()
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geom, gdata)
        for g, bMg in zip(geom.geometryObjects, gdata.oMg):
            expected = (arm.base * bMg).homogeneous
            expected[:3, :3] = expected[:3, :3] @ np.diag(g.meshScale)
            drawn = transform(window, f"coop_pin/arm{i}/visuals/{g.name}")
            assert np.allclose(drawn, expected, atol=PLACE_TOL), f"arm {i} mesh {g.name} misplaced"


def test_drawn_hand_sits_on_the_end_effector_frame(panda):
    """The hand mesh + URDF TCP offset lands on Arm.ee_pose: checks base and FK together."""
    window, vis = offline()
    SystemScene(panda, vis).display(panda.q0)
    for i, (arm, q) in enumerate(zip(panda.arms, panda.q0)):
        wMhand = transform(window, f"coop_pin/arm{i}/visuals/panda_hand_0")
        tcp = (wMhand @ np.array([0.0, 0.0, PANDA_TCP, 1.0]))[:3]
        assert np.allclose(tcp, arm.ee_pose(q).translation, atol=1e-6), f"arm {i}: hand not at its EE"


def test_derived_arms_are_drawn_like_their_source(panda):
    """A system of derived arms (controller copies) draws the same meshes at the same places."""
    from coop_pin import CooperativeSystem
    derived = CooperativeSystem([a.derived() for a in panda.arms], panda.object, panda.grasps, gravity=panda.gravity)
    drawn = []
    for system in (panda, derived):
        window, vis = offline()
        SystemScene(system, vis).display(panda.q0)
        drawn.append([transform(window, f"coop_pin/arm{i}/visuals/{g.name}")
                      for i, a in enumerate(system.arms) for g in a.visual_model().geometryObjects])
    assert len(drawn[1]) == len(drawn[0]) > 0 and np.allclose(drawn[0], drawn[1], atol=PLACE_TOL)


def test_object_box_is_drawn_at_the_object_pose(panda):
    window, vis = offline()
    wMo = panda.object_pose0 * pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), np.array([0.01, 0.02, 0.03]))
    SystemScene(panda, vis).display(panda.q0, object_pose=wMo)
    assert np.allclose(transform(window, "coop_pin/object"), wMo.homogeneous, atol=PLACE_TOL)
    box = umsgpack.unpackb(node(window, "coop_pin/object").object)["object"]["geometries"][0]
    assert [box["width"], box["height"], box["depth"]] == list(panda.object.box)


WHOLE_ROBOT_ARMS = {   # scenario -> (each arm's own moving wrist geometry, a shared body part)
    "dual_baxter_box": (("left_wrist_0", "right_wrist_0"), "torso_0"),
    "tiago_dual_box": (("arm_left_6_link_0", "arm_right_6_link_0"), "torso_lift_link_0"),
}


@pytest.mark.parametrize("name", sorted(WHOLE_ROBOT_ARMS))
def test_whole_robot_arms_draw_the_shared_body_and_each_arm_exactly_once(name):
    """Baxter's and TIAGo's arm models each carry the whole robot: it must be drawn once."""
    system = load_scenario(ROBOTS / f"{name}.toml")
    wrists, shared = WHOLE_ROBOT_ARMS[name]
    models = [arm.visual_model() for arm in system.arms]
    everything = {g.name for m in models for g in m.geometryObjects}
    drawn = Counter(g.name for m in scene_geometry(system) for g in m.geometryObjects)
    assert set(drawn) == everything, f"missing: {everything - set(drawn)}"
    assert max(drawn.values()) == 1, f"drawn twice: {[n for n, c in drawn.items() if c > 1]}"
    kept = scene_geometry(system)
    for wrist, model in zip(wrists, kept):
        moving = {g.name for g in model.geometryObjects if g.parentJoint != 0}
        assert wrist in moving, f"{name}: each arm must draw its own moving wrist {wrist}"
    assert shared in {g.name for g in kept[0].geometryObjects}, f"{name}: the shared body belongs to the first arm"


def test_separate_robots_keep_all_their_geometry(panda):
    for arm, model in zip(panda.arms, scene_geometry(panda)):
        assert len(model.geometryObjects) == len(arm.visual_model().geometryObjects)


def test_force_arrows_start_at_the_ee_and_end_at_origin_plus_scaled_force(panda):
    window, vis = offline()
    style = SceneStyle(force_scale=0.01)
    h = np.array([[3.0, -4.0, 12.0, 1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    SystemScene(panda, vis, style=style).display(panda.q0, wrenches=h)
    for i, arm in enumerate(panda.arms):
        path = f"coop_pin/wrenches/arm{i}/total"
        wMa = transform(window, path)
        length = properties(window, f"{path}/shaft")["scale"][1]
        tip = wMa @ np.array([*properties(window, f"{path}/head")["position"], 1.0])
        assert np.allclose(wMa[:3, 3], arm.ee_pose(panda.q0[i]).translation, atol=PLACE_TOL)
        assert np.allclose(tip[:3], wMa[:3, 3] + style.force_scale * h[i, :3], atol=1e-9), f"arm {i} tip"
        assert length == pytest.approx(style.force_scale * np.linalg.norm(h[i, :3]), abs=1e-8)
    assert properties(window, "coop_pin/wrenches/arm1/total/head")["scale"][0] < 1e-8, "zero force: no head"
    assert "internal" not in node(window, "coop_pin/wrenches/arm0"), "internal arrows only when given"


def test_ghost_frame_follows_its_setpoint(panda):
    window, vis = offline()
    scene = SystemScene(panda, vis)
    scene.add_setpoint("goal", box=panda.object.box)
    wMd = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.3, 0.0), np.array([0.4, 0.1, 0.6]))
    scene.display(panda.q0, setpoints={"goal": wMd})
    assert np.allclose(transform(window, "coop_pin/setpoints/goal"), wMd.homogeneous, atol=PLACE_TOL)
    ghost = umsgpack.unpackb(node(window, "coop_pin/setpoints/goal/ghost").object)["object"]["materials"][0]
    assert ghost["transparent"] and ghost["opacity"] == SceneStyle().ghost_opacity


def test_bad_display_input_is_named_before_drawing(panda):
    window, vis = offline()
    scene = SystemScene(panda, vis)
    for kwargs, name, value in (({"wrenches": np.zeros(6)}, "wrenches", (6,)),
                                ({"internal": np.zeros((1, 6))}, "internal", (1, 6)),
                                ({"q": panda.q0[:1]}, "q", 1),
                                ({"setpoints": {"goal": pin.SE3.Identity()}}, "setpoints", "goal")):
        with pytest.raises(InputError) as err:
            scene.display(**{"q": panda.q0, **kwargs})
        assert (err.value.name, err.value.value) == (name, value)
    assert node(window, "coop_pin/object").transform is None, "nothing may be drawn for bad input"


def test_offline_window_refuses_to_block():
    window, vis = offline()
    for call in (vis.get_image, vis.wait):
        with pytest.raises(NotImplementedError):
            call()


# ----------------------------------------------------------------------------------- HTML export
@pytest.fixture(scope="module")
def exported(panda, lift, tmp_path_factory):
    T = len(lift.t)
    h = np.zeros((T, 2, 6))
    h[:, :, 2] = 9.0
    goal = Ghost(np.repeat(lift.object_pose[-1:], T, axis=0), panda.object.box)
    traj = SimpleNamespace(t=lift.t, q=lift.q, object_pose=lift.object_pose, wrenches=h)
    path = tmp_path_factory.mktemp("html") / "lift.html"
    result = export_html(panda, traj, path, speed=0.5, internal=0.5 * h, ghosts={"goal": goal})
    return result, path.read_text(encoding="utf-8")


def test_html_loads_nothing_from_the_network(exported):
    _, html = exported
    assert not re.search(r"<(script|link|img|iframe)[^>]*\s(src|href)\s*=", html), "external element"
    assert not re.search(r"""(src|href)\s*=\s*["']?https?:|url\(\s*["']?https?:|import\s*\(\s*["']https?:""", html)
    listed = html.split("var commands = [")[1].split("];")[0].split(",\n")
    assert listed and all(c.strip().startswith('"data:') for c in listed), "every command must be a data: URL"
    assert len(COMMAND.findall(html)) == len(listed)


def test_html_runs_the_animation_after_every_object_exists(exported):
    """An animation bound before set_object replaces a node's placeholder never moves that mesh."""
    kinds = [c["type"] for c in commands(exported[1])]
    assert kinds[-1] == "set_animation" and kinds.count("set_animation") == 1
    assert "for (const url of commands)" in exported[1] and "await fetch(url)" in exported[1], "run in order"


def test_html_animation_has_one_keyframe_per_sample(exported, panda, lift):
    result, html = exported
    T, dt, speed = len(lift.t), 0.1, 0.5
    animations = [c for c in commands(html) if c["type"] == "set_animation"]
    assert len(animations) == 1 and result.frames == T
    clips = {a["path"]: a["clip"] for a in animations[0]["animations"]}
    for i, arm in enumerate(panda.arms):
        for g in arm.visual_model().geometryObjects:
            assert f"/meshcat/coop_pin/arm{i}/visuals/{g.name}" in clips, f"{g.name} of arm {i} not animated"
    for path, clip in clips.items():
        assert clip["fps"] == pytest.approx(speed / dt), path
        for track in clip["tracks"]:
            times = [key["time"] for key in track["keys"]]
            assert np.allclose(times, np.arange(T)), f"{path} {track['name']}: one key per sample"
    obj = {t["name"]: np.array([k["value"] for k in t["keys"]]) for t in clips["/meshcat/coop_pin/object"]["tracks"]}
    assert np.allclose(obj[".position"], lift.object_pose[:, :3], atol=1e-12)
    dots = np.abs(np.sum(obj[".quaternion"] * lift.object_pose[:, 3:], axis=1))  # both (x, y, z, w)
    assert np.allclose(dots, 1.0, atol=1e-9), "object orientation keys differ from the trajectory"
    assert result.duration_s == pytest.approx((T - 1) * dt / speed)


def test_keyframe_times_follow_uneven_sampling():
    fps, frames = pb._keyframe_times(np.array([0.0, 0.1, 0.2, 0.4]), speed=2.0)
    assert fps == pytest.approx(20.0) and np.allclose(frames, [0.0, 1.0, 2.0, 4.0])


def test_live_replay_is_rate_limited_and_ends_on_the_last_sample():
    wall = np.linspace(0.0, 1.0, 1001)  # 1 kHz samples, 1 s
    shown = pb.replay_indices(wall, rate_hz=30.0)
    assert shown[0] == 0 and shown[-1] == 1000 and np.all(np.diff(shown) > 0)
    assert len(shown) == 31, "30 ticks in [0, 1) s plus the last sample"
    assert np.allclose(wall[shown[:-1]], np.arange(30) / 30.0, atol=1e-3)
    assert list(pb.replay_indices(np.array([0.0]), 30.0)) == [0]


@pytest.mark.parametrize("field, value, name", [
    ("t", np.array([0.0, 0.1, 0.1, 0.3, 0.4]), "t"),
    ("q", np.zeros((5, 2, 6)), "q"),
    ("object_pose", np.zeros((5, 7)), "object_pose[0]"),
    ("wrenches", np.zeros((5, 3, 6)), "wrenches"),
])
def test_bad_trajectory_is_named_before_any_drawing(panda, lift, field, value, name):
    traj = SimpleNamespace(t=lift.t, q=lift.q, object_pose=lift.object_pose, wrenches=None)
    setattr(traj, field, value)
    with pytest.raises(InputError) as err:
        pb.Playback.of(panda, traj)
    assert err.value.name == name


@pytest.mark.parametrize("speed", [0.0, -1.0, float("nan"), "fast"])
def test_bad_speed_is_named(panda, lift, tmp_path, speed):
    with pytest.raises(InputError) as err:
        export_html(panda, lift, tmp_path / "x.html", speed=speed)
    assert err.value.name == "speed" and err.value.value is speed
    assert not list(tmp_path.iterdir()), "nothing is written for bad input"


@pytest.mark.parametrize("rate", [0.0, float("inf")])
def test_bad_live_rate_is_named_before_a_server_starts(panda, lift, rate):
    with pytest.raises(InputError) as err:
        pb.play_live(panda, lift, rate_hz=rate)
    assert err.value.name == "rate_hz" and err.value.value is rate


def test_playback_reads_trajectory_files_through_trajectory_load(panda, lift, tmp_path):
    """The one reader: a Trajectory.save file plays back; the arrays-only .npz the old playback
    loader accepted is refused with the missing arrays named."""
    zero = [np.zeros(a.nv) for a in panda.arms]
    tr = simulate(panda, panda.q0, zero, lambda t, q, v: zero, duration=0.004, dt=0.002)
    back = Trajectory.load(tr.save(tmp_path / "sim.npz"))
    played = pb.Playback.of(panda, back)
    assert np.array_equal(played.q, tr.q) and np.array_equal(played.wrenches, tr.wrenches)
    path = tmp_path / "lift.npz"
    np.savez(path, t=lift.t, q=lift.q, object_pose=lift.object_pose, meta=np.array('{"system": "x"}'))
    with pytest.raises(FileFormatError) as err:
        Trajectory.load(path)
    assert err.value.path == str(path) and "object_twist" in err.value.args[0]
