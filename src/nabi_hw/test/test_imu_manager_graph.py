"""The real imu_manager process against the VN-100 emulator process on a pty: imu/data in
base_link ENU/FLU with covariances, diagnostics, and unplug/replug recovery without a restart."""
from __future__ import annotations

import signal
import threading

import pytest

from nabi_model.stamps import stamp_s

from hw_graph import Processes, RosProbe, domain_id, graph_namespace, wait_for, write_config

pytestmark = pytest.mark.timeout(240)
T = 45.0


@pytest.fixture(autouse=True)
def no_leaked_threads_or_fds():
    """As in test_bear_manager_graph: threads are checked; DDS makes fds a poor measure."""
    before = set(threading.enumerate())
    yield
    extra = [t for t in threading.enumerate() if t not in before and t.is_alive()]
    assert not extra, f"threads left running: {extra}"


def test_imu_manager_publishes_and_recovers(tmp_path):
    from sensor_msgs.msg import Imu

    domain = domain_id(2)
    procs = Processes(tmp_path, domain)
    link = str(tmp_path / "imu_port")
    config = write_config(tmp_path, {"imu": link})
    probe = None
    try:
        # heading east in NED (yaw 90 deg) is ENU yaw 0: the identity quaternion
        emu = procs.start_emulator("emu_imu", "nabi_hw.emulators.vn100", link,
                                   "--ypr-deg", "90", "0", "0")
        ns = graph_namespace(2)
        node = procs.start("imu_manager", "-m", "nabi_hw.nodes.imu_manager", "--ros-args",
                           "-r", f"__ns:={ns}", "-p", f"config_file:={config}")
        probe = RosProbe(domain, namespace=ns)
        probe.subscribe(Imu, "imu/data")
        probe.subscribe_diagnostics()

        def diag():
            return probe.diagnostics("VN-100")

        wait_for(lambda: probe.count("imu/data") > 100, 90, "imu/data flowing",
                 detail=procs.logs)
        msg = probe.latest("imu/data")
        assert msg.header.frame_id == "base_link"
        o = msg.orientation
        assert [o.x, o.y, o.z, abs(o.w)] == pytest.approx([0, 0, 0, 1], abs=1e-5)
        a = msg.linear_acceleration
        assert [a.x, a.y, a.z] == pytest.approx([0, 0, 9.80665], abs=1e-3)  # specific force, up
        assert msg.orientation_covariance[0] == pytest.approx(0.0087 ** 2)
        assert msg.orientation_covariance[8] == pytest.approx(0.035 ** 2)
        assert msg.angular_velocity_covariance[4] == pytest.approx(0.0035 ** 2)
        assert msg.linear_acceleration_covariance[1] == 0.0
        stamps = [stamp_s(m.header.stamp) for m in probe.messages("imu/data")[-50:]]
        assert all(b > a for a, b in zip(stamps, stamps[1:]))  # sensor-time stamps, in order
        level, message, values, _ = wait_for(diag, T, "IMU diagnostics")
        assert int(values["packets"]) > 0 and values["baudrate"] == "921600"
        # the loop's deadline accounting: a tick per sample, latency from the sensor's stamp
        level, message, values, _ = wait_for(lambda: (d := diag()) and int(d[2]["loop_ticks"]) > 10 and d,
                                             T, "IMU loop figures")
        assert int(values["loop_latency_count"]) > 0 and float(values["loop_latency_ms_p50"]) >= 0

        emu.send_signal(signal.SIGUSR1)  # unplug
        wait_for(lambda: diag()[0] == 2 and "not connected" in diag()[1], T,
                 "diagnostics name the lost port", detail=lambda: f"{diag()}\n{procs.logs()}")
        n = probe.count("imu/data")
        emu.send_signal(signal.SIGUSR2)  # replug
        wait_for(lambda: probe.count("imu/data") > n + 100, T, "samples again after replug",
                 detail=procs.logs)
        wait_for(lambda: diag()[0] == 0 and int(diag()[2]["reconnects"]) >= 1, T,
                 "diagnostics OK again", detail=lambda: f"{diag()}\n{procs.logs()}")
        assert node.poll() is None  # recovered without a restart
    finally:
        if probe is not None:
            probe.close()
        codes = procs.stop_all()
    assert codes["imu_manager"] == 0, procs.logs()
