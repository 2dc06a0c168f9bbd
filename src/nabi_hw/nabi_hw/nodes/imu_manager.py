"""imu_manager: the VN-100 IMU node, publishing ``imu/data`` as the simulator does.

The driver (nabi_hw.drivers.vn100) negotiates the baud rate, configures binary output
register 75 (TimeStartup, Quaternion, AngularRate, Accel at ``imu.rate_hz``: 400 or 800 Hz)
and stamps each sample on the host clock from the sensor's TimeStartup. A dedicated loop
thread reads samples as they arrive (not a ROS timer: the sensor is the clock) and publishes
each one; rclpy spins in the main thread.

``imu/data`` (sensor_msgs/Imu, reliable depth 1000): frame ``imu.frame_id`` (base_link: the IMU
sits at the body centre, axes along the body), REP-103 frames -- orientation of base_link
(FLU) in ENU, angular velocity and specific force in FLU (+9.81 m/s^2 on z at rest), converted
from the device's NED/FRD by ``vn100_protocol.to_enu_flu``. Covariances are diagonal from the
configured 1-sigma noise (row-major 3x3); orientation_covariance[0] = -1 when a sample carries
no valid orientation, as sensor_msgs/Imu prescribes.

``diagnostics``: packets, rate, CRC/checksum errors, missed packets, timeouts, reconnects,
clock offset; ERROR while the link is down or no sample arrived for ``imu.stale_after_s``.
The driver reconnects by itself when the port returns. Parameter: ``config_file`` (the
hardware YAML; default nabi_hw/config/hardware.yaml), validated at start.
"""
from __future__ import annotations

import math
import sys
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import Imu

from nabi_model.realtime import IdleCollector, LoopStats
from nabi_ros import publish_final, run_node
from nabi_ros.diagnostics import node_array_bytes, status as diagnostic_status
from nabi_ros.parameters import declare_parameters
from nabi_ros.cdr import ImuEncoder
from nabi_ros.qos import DEFAULT_QOS, STATE_QOS

from nabi_hw.config import load_hardware_config
from nabi_hw.core.vn100_protocol import BinaryOutputConfig, Vn100TimeoutError, to_enu_flu
from nabi_hw.drivers.vn100 import Vn100
from nabi_hw.nodes.common import HardwareNode, require_system_clock

OPEN_PATIENCE_S = 2.0


def diagonal(variances) -> list[float]:
    return np.diag(np.asarray(variances, dtype=float)).ravel().tolist()


class ImuManager(HardwareNode):
    PARAMS = {
        # name: (default, description, range or choices) -- nabi_ros.parameters
        "config_file": ("", "hardware YAML (imu section: port, baud, rate, frame, noise); "
                            "empty: nabi_hw/config/hardware.yaml", None),
    }

    def __init__(self):
        super().__init__("imu_manager")
        require_system_clock(self)
        self.cfg = load_hardware_config(declare_parameters(self, self.PARAMS)["config_file"] or None).imu
        cfg = self.cfg
        self.imu = Vn100(cfg.port, baudrate=cfg.baudrate,
                         output=BinaryOutputConfig(rate_hz=cfg.rate_hz),
                         read_timeout_s=cfg.read_timeout_s, stale_after_s=cfg.stale_after_s)
        self.pub_imu = self.create_publisher(Imu, "imu/data", STATE_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", DEFAULT_QOS)
        self._orientation_cov = diagonal(np.square(cfg.orientation_stddev_rad))
        self._absent_cov = [-1.0] + [0.0] * 8
        self._gyro_cov = diagonal([cfg.angular_velocity_stddev_rad_s ** 2] * 3)
        self._accel_cov = diagonal([cfg.linear_acceleration_stddev_m_s2 ** 2] * 3)
        self._imu_cdr = ImuEncoder(cfg.frame_id)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.published = 0
        self.without_orientation = 0
        self._last_sample_s = -math.inf
        self._rate_t0 = time.monotonic()
        self._rate_n0 = 0
        self.rate_hz = 0.0
        # deadline accounting (wall clock): a tick per sample published, latency from the
        # sensor's time stamp (mapped to the system clock) to the publication
        self.loop_stats = LoopStats(1.0 / cfg.rate_hz)
        self.idle_collector = IdleCollector()
        self.realtime_line = ""

    def start(self) -> None:
        """Open the port, negotiate, configure; then start the loop thread. A sensor that does
        not answer is tried again for OPEN_PATIENCE_S: when every process of the graph starts
        at once its replies came later than the 60 ms probe in hardware-in-the-loop runs (the
        node exited 2); a missing port still fails at once."""
        give_up = time.monotonic() + OPEN_PATIENCE_S
        while True:
            try:
                self.imu.open()
                break
            except Vn100TimeoutError:
                if time.monotonic() > give_up:
                    raise
        self.get_logger().info(f"VN-100 ({self.imu.model or 'model unknown'}) on {self.cfg.port} "
                               f"at {self.imu.baudrate} baud, {self.cfg.rate_hz:.0f} Hz")
        self._last_sample_s = time.monotonic()
        self._thread = threading.Thread(target=self._loop, name="imu_loop", daemon=True)
        self._thread.start()

    def shutdown(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        publish_final(lambda: self._publish_diagnostics(time.monotonic()))  # the whole run's figures
        self.imu.close()

    def _loop(self) -> None:
        period = 1.0 / self.cfg.diagnostics_rate_hz
        next_diag = time.monotonic()
        logger = self.get_logger()
        while not self._stop.is_set() and self.context.ok():
            try:
                samples = self.imu.read()  # waits up to read_timeout_s for data
                started = time.monotonic()
                for sample in samples:
                    data, stamp_ns = self._imu_bytes(sample)
                    self.pub_imu.publish(data)
                    self.loop_stats.tick(time.monotonic())
                    self.loop_stats.latency(time.time_ns() * 1e-9 - stamp_ns * 1e-9)
                if samples:
                    self.loop_stats.busy(time.monotonic() - started)
                    self.idle_collector.maybe_collect(0.5 * self.loop_stats.period_s)
                if samples:
                    self._last_sample_s = time.monotonic()
                elif not self.imu.connected:
                    self._stop.wait(0.005)  # reconnecting: the driver backs off on its own
                now = time.monotonic()
                if now >= next_diag:
                    next_diag = now + period
                    self._publish_diagnostics(now)
            except Exception as exc:  # a bug must not end the node silently
                if not self.context.ok():
                    break
                logger.error(f"imu loop error {type(exc).__name__}: {exc}")
                self._stop.wait(0.1)

    def _imu_bytes(self, sample) -> tuple[bytes, int]:
        """imu/data for one sample in ENU/FLU, encoded by nabi_ros.cdr (rclpy's conversion was
        most of a publication's cost); a quantity the sensor did not send goes out as zeros
        with covariance[0] = -1, as sensor_msgs/Imu prescribes for a missing estimate. Returns
        the bytes and the stamp [ns, system clock]."""
        r = to_enu_flu(sample)
        stamp_ns = r.stamp_ns if r.stamp_ns is not None else time.time_ns()
        stamp = divmod(int(stamp_ns), 1_000_000_000)
        if r.orientation_xyzw is not None:
            orientation, orientation_cov = r.orientation_xyzw.tolist(), self._orientation_cov
        else:
            orientation, orientation_cov = (0.0, 0.0, 0.0, 1.0), self._absent_cov
            self.without_orientation += 1
        if r.angular_velocity_rad_per_s is not None:
            gyro, gyro_cov = r.angular_velocity_rad_per_s.tolist(), self._gyro_cov
        else:
            gyro, gyro_cov = (0.0, 0.0, 0.0), self._absent_cov
        if r.linear_acceleration_m_per_s2 is not None:
            accel, accel_cov = r.linear_acceleration_m_per_s2.tolist(), self._accel_cov
        else:
            accel, accel_cov = (0.0, 0.0, 0.0), self._absent_cov
        self.published += 1
        return self._imu_cdr.encode(stamp, orientation, orientation_cov, gyro, gyro_cov, accel,
                                    accel_cov), int(stamp_ns)

    def _publish_diagnostics(self, now: float) -> None:
        s = self.imu.statistics()
        if now > self._rate_t0:
            self.rate_hz = (self.published - self._rate_n0) / (now - self._rate_t0)
        self._rate_t0, self._rate_n0 = now, self.published
        silent = now - self._last_sample_s
        faults = []
        if not self.imu.connected:
            why = f": {self.imu.last_fault}" if self.imu.last_fault is not None else ""
            faults.append(f"port {self.cfg.port} not connected, reconnecting{why}")
        if silent > self.cfg.stale_after_s:
            faults.append(f"no sample for {silent:.2f} s")
        if faults:
            level, message = DiagnosticStatus.ERROR, "fault: " + "; ".join(faults)
        elif self.rate_hz < 0.5 * self.cfg.rate_hz:
            level, message = DiagnosticStatus.WARN, (f"streaming below rate: {self.rate_hz:.0f} "
                                                     f"of {self.cfg.rate_hz:.0f} Hz")
        else:
            level, message = DiagnosticStatus.OK, "streaming"
        values = [("port", self.cfg.port), ("baudrate", s.baudrate),
                  ("rate_hz", f"{self.rate_hz:.1f}"), ("published", self.published),
                  ("without_orientation", self.without_orientation), ("faults", "; ".join(faults)),
                  ("packets", s.packets), ("missed_packets", s.missed_packets),
                  ("crc_errors", s.crc_errors), ("ascii_checksum_errors", s.ascii_checksum_errors),
                  ("format_errors", s.format_errors), ("truncated", s.truncated),
                  ("garbage_bytes", s.garbage_bytes), ("device_errors", s.device_errors),
                  ("timeouts", s.timeouts), ("disconnects", s.disconnects),
                  ("reconnects", s.reconnects), ("reconnect_failures", s.reconnect_failures),
                  ("clock_offset_ns", s.clock_offset_ns), ("realtime", self.realtime_line),
                  ("gc_collections", self.idle_collector.collections),
                  *self.loop_stats.values().items()]
        self.pub_diag.publish(node_array_bytes(self, [diagnostic_status(
            level, f"{self.get_name()}: VN-100", message, self.cfg.port, values)]))


def main(args=None) -> int:
    return run_node(ImuManager, "imu_manager", args)


if __name__ == "__main__":
    sys.exit(main())
