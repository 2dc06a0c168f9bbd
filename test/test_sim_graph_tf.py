"""Graph test (issue 18 item 2): the robot in a 3D viewer. `scripts/nabi sim --record` of a
pronking run in a namespace, the bag read back with the mcap reader:

- /tf, /tf_static and robot_description are in the bag with their schemas (the standard
  tf2_msgs/msg/TFMessage and std_msgs/msg/String), robot_description latched, holding the
  installed URDF; /tf and /tf_static global though the graph is namespaced;
- the frames on /tf, composed as a tf listener composes them, are MuJoCo's body and site poses
  at the same simulated time: each joint frame, stamped with its joint state's time, against
  MuJoCo's kinematics of that joint state (exactly: float64 all the way, 1e-6), and the
  whole robot in the world against the true state (the simulator's ground truth) within the
  estimator's error (ESTIMATE_TOL_*); the simulator's world -> base_link_truth is its ground
  truth at the same stamp;
- the shipped Foxglove layout is well formed and every topic, field and frame it names is in
  such a bag.
"""
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
from nabi_testing import require

require("rclpy")
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from nabi_testing.bringup_graph import namespace, run_recorded_sim

from nabi_model.model import load_mujoco  # noqa: E402
from nabi_model.names import JOINT_NAMES  # noqa: E402
from nabi_model.urdf import urdf_path  # noqa: E402

SALT = 31
DURATION_S = 8.0  # the stand-up (about 3 s), then pronking: the joints move fast
GLOBAL = ("/tf", "/tf_static")
LAYOUT = Path(__file__).resolve().parents[1] / "src" / "nabi_bringup" / "config" / "foxglove_layout.json"
# The published frames against MuJoCo's kinematics of the same joint state: both are float64
# forward kinematics of the same MJCF (they agree to 1e-9 in test_urdf_frames), carried as
# float64 in CDR.
EXACT_M, EXACT_RAD = 1e-6, 1e-6
# The robot drawn at the estimate (odom -> base_link) against the true robot: the estimator's
# error. Lockstep pronking, the first seconds: its base position error stays within about 2 cm
# and its attitude within about 0.01 rad (docs/BENCHMARKS.md, Estimation); a link 0.75 m from the
# base adds the attitude error times that; the true base is taken up to 2 ms (half its 250 Hz
# period) from the joint state, at up to 1.5 m/s while hopping: 3 mm.
ESTIMATE_TOL_M, ESTIMATE_TOL_RAD = 0.06, 0.05


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("tf") / "run"
    ns = namespace(SALT)
    code, out = run_recorded_sim(SALT, path, ns, DURATION_S, "--gait", "pronk")
    assert code == 0, out[-4000:]
    return path, ns


def read(path: Path, topics=None):
    """(channels {topic: (schema name, schema text, offered QoS)}, messages [(topic, msg)])."""
    mcap_file = next(path.glob("*.mcap"))
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = {c.topic: (summary.schemas[c.schema_id].name,
                              summary.schemas[c.schema_id].data.decode(),
                              c.metadata.get("offered_qos_profiles", ""))
                    for c in summary.channels.values()}
        messages = [(channel.topic, msg) for _, channel, _, msg
                    in reader.iter_decoded_messages(topics=topics)]
    return channels, messages


def t_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def quat_matrix(quat_wxyz) -> np.ndarray:
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_wxyz, dtype=float))
    return R.reshape(3, 3)


def pose(transform):
    """(p (3,), R (3, 3)) of a geometry_msgs/Transform."""
    v, q = transform.translation, transform.rotation
    return np.array([v.x, v.y, v.z]), quat_matrix([q.w, q.x, q.y, q.z])


def compose(parent_pose, child_pose):
    (p, R), (t, Rc) = parent_pose, child_pose
    return p + R @ t, R @ Rc


def rotation_angle(R1, R2) -> float:
    """The angle of R1^T R2, rad (atan2 of its sine and cosine: precise near 0, where arccos
    of the trace is not)."""
    D = R1.T @ R2
    sine = 0.5 * np.linalg.norm([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]])
    return float(np.arctan2(sine, 0.5 * (np.trace(D) - 1.0)))


def mujoco_poses(mj_model, base_p, base_quat_wxyz, q_joints):
    data = mujoco.MjData(mj_model)
    data.qpos[0:3], data.qpos[3:7], data.qpos[7:] = base_p, base_quat_wxyz, q_joints
    mujoco.mj_kinematics(mj_model, data)
    poses = {mj_model.body(b).name: (data.xpos[b].copy(), data.xmat[b].reshape(3, 3).copy())
             for b in range(1, mj_model.nbody)}
    poses.update({mj_model.site(s).name: (data.site_xpos[s].copy(), data.site_xmat[s].reshape(3, 3).copy())
                  for s in range(mj_model.nsite)})
    return poses


def test_tf_and_robot_description_are_in_the_bag_with_their_schemas(bag):
    path, ns = bag
    channels, messages = read(path, topics=["/tf_static", f"{ns}/robot_description"])
    for topic, schema in (("/tf", "tf2_msgs/msg/TFMessage"), ("/tf_static", "tf2_msgs/msg/TFMessage"),
                          (f"{ns}/robot_description", "std_msgs/msg/String")):
        assert topic in channels, f"{topic} not in the bag: {sorted(channels)}"
        assert channels[topic][0] == schema
    # ros2msg: the type's own fields, then each type it uses behind "MSG: <type>"
    own, *used = channels["/tf"][1].split("\n" + "=" * 80 + "\n")
    assert [line for line in own.splitlines() if line and not line.startswith("#")] == \
        ["geometry_msgs/TransformStamped[] transforms"]
    assert {"MSG: geometry_msgs/msg/TransformStamped", "MSG: geometry_msgs/msg/Quaternion"} <= \
        {part.splitlines()[0] for part in used}
    for latched in ("/tf_static", f"{ns}/robot_description"):
        assert "durability: transient_local" in channels[latched][2], latched
    descriptions = [m.data for topic, m in messages if topic.endswith("/robot_description")]
    assert descriptions == [urdf_path().read_text()]
    static = {(t.header.frame_id, t.child_frame_id): t.transform
              for topic, m in messages if topic == "/tf_static" for t in m.transforms}
    assert {("world", "odom"), ("base_link", "imu"), ("front_tibia", "front_foot"),
            ("back_tibia", "back_foot")} <= set(static)
    p, R = pose(static[("world", "odom")])
    assert np.array_equal(p, np.zeros(3)) and np.array_equal(R, np.eye(3))


def test_the_frames_on_tf_are_mujocos_body_poses_at_the_same_time(bag):
    path, ns = bag
    _, messages = read(path, topics=["/tf", "/tf_static", f"{ns}/joint_states", f"{ns}/sim/ground_truth"])
    mj_model = load_mujoco()
    joints, truth, static, estimator_tf, truth_tf = {}, {}, {}, [], []
    for topic, m in messages:
        if topic.endswith("/joint_states"):
            idx = [list(m.name).index(j) for j in JOINT_NAMES]
            joints[t_ns(m.header.stamp)] = np.asarray(m.position)[idx]
        elif topic.endswith("/sim/ground_truth"):
            p, q = m.pose.pose.position, m.pose.pose.orientation
            truth[t_ns(m.header.stamp)] = (np.array([p.x, p.y, p.z]), np.array([q.w, q.x, q.y, q.z]))
        elif topic == "/tf_static":
            static.update({(t.header.frame_id, t.child_frame_id): t for t in m.transforms})
        elif any(t.child_frame_id == "base_link_truth" for t in m.transforms):
            truth_tf.append(m.transforms[0])
        else:
            estimator_tf.append(m.transforms)
    assert len(estimator_tf) >= 0.8 * DURATION_S * 50, "the estimator's /tf at 50 Hz"
    assert len(truth_tf) >= 0.9 * DURATION_S * 50, "the simulator's truth on /tf at 50 Hz"

    # the simulator's base_link_truth is its ground truth of that instant
    for t in truth_tf:
        assert t.header.frame_id == "world"
        p_true, quat_true = truth[t_ns(t.header.stamp)]
        p, R = pose(t.transform)
        assert np.allclose(p, p_true, atol=1e-12)
        assert rotation_angle(R, quat_matrix(quat_true)) < 1e-9

    truth_stamps = np.array(sorted(truth))
    world_odom = pose(static[("world", "odom")].transform)
    checked = hopping = 0
    worst_estimate_m = 0.0
    for transforms in estimator_tf:
        by_child = {t.child_frame_id: t for t in transforms}
        base = by_child["base_link"]
        assert base.header.frame_id == "odom"
        joint_stamps = {t_ns(t.header.stamp) for t in transforms if t.child_frame_id != "base_link"}
        assert len(joint_stamps) == 1, "the joint frames of one message are of one joint state"
        tj = joint_stamps.pop()
        assert 0 <= t_ns(base.header.stamp) - tj < 1_000_000, "the joint state the estimate fused"
        q = joints[tj]  # (KeyError: a joint frame stamped with no joint state's time)
        # the frames composed down from world, as a listener does
        frames = {"world": (np.zeros(3), np.eye(3))}
        frames["odom"] = compose(frames["world"], world_odom)
        pending = [(t.header.frame_id, t.child_frame_id, pose(t.transform))
                   for t in list(transforms) + list(static.values())]
        while pending:
            left = [(parent, child, T) for parent, child, T in pending if parent not in frames]
            for parent, child, T in pending:
                if parent in frames:
                    frames[child] = compose(frames[parent], T)
            assert len(left) < len(pending), f"frames not connected to world: {left}"
            pending = left
        # exact: MuJoCo's kinematics of this joint state at the published base pose
        base_p, base_R = frames["base_link"]
        base_quat = np.empty(4)
        mujoco.mju_mat2Quat(base_quat, base_R.reshape(9))
        expected = mujoco_poses(mj_model, base_p, base_quat, q)
        for name, (p, R) in expected.items():
            if name == "ground":
                continue
            assert np.allclose(frames[name][0], p, atol=EXACT_M), (name, tj)
            assert rotation_angle(frames[name][1], R) < EXACT_RAD, (name, tj)
        # the true robot at the same time: the ground truth nearest the joint state
        nearest = int(truth_stamps[np.argmin(np.abs(truth_stamps - tj))])
        assert abs(nearest - tj) <= 2_000_000
        true_poses = mujoco_poses(mj_model, *truth[nearest], q)
        for name, (p, R) in true_poses.items():
            if name == "ground":
                continue
            error_m = float(np.linalg.norm(frames[name][0] - p))
            worst_estimate_m = max(worst_estimate_m, error_m)
            assert error_m < ESTIMATE_TOL_M, (name, tj, error_m)
            assert rotation_angle(frames[name][1], R) < ESTIMATE_TOL_RAD, (name, tj)
        checked += 1
        hopping += truth[nearest][0][2] > 0.6  # the base above its standing height: in flight
    assert checked == len(estimator_tf) and hopping > 0, "the run never hopped"
    print(f"worst link position against the truth: {worst_estimate_m * 1e3:.1f} mm")


def layout_paths(layout: dict) -> list[str]:
    """The message paths (`/topic.field.field`) the layout's panels plot or show."""
    paths = []
    for panel_id, config in layout["configById"].items():
        if panel_id.startswith(("Plot!", "StateTransitions!")):
            paths += [p["value"] for p in config["paths"]]
    return paths


def panel_ids(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return panel_ids(node["first"]) + panel_ids(node["second"])


def test_the_foxglove_layout_names_what_a_bag_holds(bag):
    path, ns = bag
    layout = json.loads(LAYOUT.read_text())
    assert set(layout) >= {"configById", "layout", "globalVariables", "userNodes"}
    assert sorted(panel_ids(layout["layout"])) == sorted(layout["configById"])
    kinds = {panel_id.split("!")[0] for panel_id in layout["configById"]}
    assert {"3D", "Plot", "StateTransitions"} <= kinds

    def in_bag(topic: str) -> str:  # the layout is for the default namespace
        return topic if topic in GLOBAL else ns + topic

    paths = layout_paths(layout)
    assert any("ground_truth" in p for p in paths) and any(p.startswith("/odom.") for p in paths)
    topics = sorted({in_bag(p.split(".", 1)[0]) for p in paths})
    channels, messages = read(path, topics=topics + ["/tf"])
    first = {}
    frames = set()
    for topic, msg in messages:
        first.setdefault(topic, msg)
        if topic == "/tf":
            frames |= {t.child_frame_id for t in msg.transforms} | {t.header.frame_id for t in msg.transforms}
    for value in paths:
        topic, fields = value.split(".", 1)
        assert in_bag(topic) in first, f"{value}: {in_bag(topic)} not in the bag"
        obj = first[in_bag(topic)]
        for field in fields.split("."):
            assert hasattr(obj, field), f"{value}: no field {field}"
            obj = getattr(obj, field)
        assert isinstance(obj, (int, float, str, bool)), f"{value} is not a value"
    three_d = next(c for k, c in layout["configById"].items() if k.startswith("3D!"))
    assert three_d["followTf"] in frames
    urdf = [layer for layer in three_d["layers"].values() if layer["layerId"] == "foxglove.Urdf"]
    assert [layer["sourceType"] for layer in urdf] == ["topic"]
    assert channels[in_bag(urdf[0]["topic"])][0] == "std_msgs/msg/String"
    grids = [layer for layer in three_d["layers"].values() if layer["layerId"] == "foxglove.Grid"]
    assert all(layer["frameId"] in frames for layer in grids)
