"""Lockstep is deterministic for a seed across the real graph: sim_node (its own process) and a
controller in the test process, over DDS, run twice with the same seed and give the same
trajectory bit for bit; a run with another seed does not.

The controller's command depends on the state it answers (the stand pose in impedance plus a
torque against each joint's measured velocity), and the robot drops from the stand keyframe in
damping first, so the half second is dynamic: a step taken without its answer, or an answer
applied a period late, changes the ground truth. The IMU (seeded noise) checks the seed. The
simulator holds its first state until the controller is matched (start_timeout_s).
"""
import subprocess
import sys
import time

from nabi_testing import require

rclpy = require("rclpy")
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402

from nabi_model import model as nabi_model  # noqa: E402
from nabi_model.names import JOINT_NAMES  # noqa: E402
from nabi_msgs.msg import JointCommand  # noqa: E402
from nabi_ros.qos import STATE_QOS  # noqa: E402
from nabi_testing.bringup_graph import domain_id, ros_env, stop_process

SIM_SECONDS = 0.5
VELOCITY_FEEDBACK_NM_S_PER_RAD = 0.8


def run_graph(salt: int, seed: int) -> tuple[dict, dict]:
    """Ground truth and IMU samples of one lockstep run, keyed by (sec, nanosec)."""
    env = ros_env(salt)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id(salt))
    node = rclpy.create_node("determinism_recorder", context=context)
    truth, imu = {}, {}

    def on_truth(m):
        p, q = m.pose.pose.position, m.pose.pose.orientation
        v, w = m.twist.twist.linear, m.twist.twist.angular
        truth[(m.header.stamp.sec, m.header.stamp.nanosec)] = (p.x, p.y, p.z, q.x, q.y, q.z, q.w,
                                                               v.x, v.y, v.z, w.x, w.y, w.z)

    def on_imu(m):
        a, w = m.linear_acceleration, m.angular_velocity
        imu[(m.header.stamp.sec, m.header.stamp.nanosec)] = (a.x, a.y, a.z, w.x, w.y, w.z)

    q_stand = nabi_model.keyframe_qpos(nabi_model.load_mujoco(), "stand")[7:13].tolist()
    n = len(JOINT_NAMES)
    command = JointCommand(name=list(JOINT_NAMES), mode=[JointCommand.MODE_IMPEDANCE] * n,
                           position_rad=q_stand, velocity_rad_s=[0.0] * n,
                           kp_nm_per_rad=[150.0] * n, kd_nm_s_per_rad=[1.0] * n)
    pub = node.create_publisher(JointCommand, "joint_commands", STATE_QOS)

    def on_state(m):  # a controller: the answer depends on the state, stamped with its stamp
        command.effort_nm = [-VELOCITY_FEEDBACK_NM_S_PER_RAD * v for v in m.velocity]
        command.header.stamp = m.header.stamp
        pub.publish(command)

    node.create_subscription(JointState, "joint_states", on_state, STATE_QOS)
    node.create_subscription(Odometry, "sim/ground_truth", on_truth, STATE_QOS)
    node.create_subscription(Imu, "imu/data", on_imu, STATE_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    procs = []
    try:
        sim = subprocess.Popen(
            [sys.executable, "-m", "nabi_sim.sim_node", "--ros-args", "-p", "clock_mode:=lockstep",
             "-p", "lockstep_timeout_s:=5.0", "-p", "start_timeout_s:=30.0",
             "-p", "ground_truth_rate_hz:=1000.0",  # every step's truth compared
             "-p", f"seed:={seed}", "-p", f"duration_s:={SIM_SECONDS}"],
            env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(sim)
        deadline = time.monotonic() + 90
        while sim.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        output = sim.stdout.read() if sim.poll() is not None else ""
        assert sim.poll() == 0, f"sim_node did not finish:\n{output}"
        settle = time.monotonic() + 1.0  # what is still in flight
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.01)
    finally:
        for proc in procs:
            stop_process(proc)
        node.destroy_node()
        rclpy.shutdown(context=context)
    return truth, imu


def common(a: dict, b: dict, at_least: int) -> list:
    keys = sorted(set(a) & set(b))
    assert len(keys) >= at_least, f"only {len(keys)} samples seen in both runs"
    return keys


def test_same_seed_same_trajectory_bit_for_bit_across_processes():
    truth_1, imu_1 = run_graph(61, seed=11)
    truth_2, imu_2 = run_graph(62, seed=11)
    keys = common(truth_1, truth_2, int(0.9 * SIM_SECONDS * 1000))
    differing = [k for k in keys if truth_1[k] != truth_2[k]]
    assert not differing, \
        f"{len(differing)} of {len(keys)} ground-truth samples differ, first at {differing[0]}"
    moved = max(abs(truth_1[k][2] - truth_1[keys[0]][2]) for k in keys)
    assert moved > 1e-3, "the run must be dynamic for the comparison to mean something"
    keys = common(imu_1, imu_2, int(0.9 * SIM_SECONDS * 400))
    assert all(imu_1[k] == imu_2[k] for k in keys)
    truth_3, imu_3 = run_graph(63, seed=12)
    keys = common(imu_1, imu_3, int(0.9 * SIM_SECONDS * 400))
    assert sum(imu_1[k] != imu_3[k] for k in keys) > 0.9 * len(keys), "another seed, other IMU noise"
