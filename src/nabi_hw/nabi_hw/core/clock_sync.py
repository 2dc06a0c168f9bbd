"""Mapping a device clock onto the host clock from receive times (no I/O).

A sensor stamps each sample with its own clock (VN-100: TimeStartup, ns since power-up). The host
sees the sample at ``t_host = t_sensor + offset + delay`` with ``delay >= 0`` (USB polling, FTDI
latency timer, bursts). The offset is estimated as the minimum of ``t_host - t_sensor`` over a
sliding window -- the least-delayed sample bounds it from above -- so a burst of late samples
does not move the estimate, and stamps come out evenly spaced at the sensor's rate. The window
bounds the effect of drift between the two clocks (50 ppm over 2 s is 100 us). A sensor clock
that jumps backwards (reset) or a gap longer than the window restarts the estimate. Output
stamps never go backwards: when a less-delayed sample lowers the offset estimate (typically
just after start on a loaded machine), stamps are held at 1 ns past the last one until the
sensor time catches up, rather than jumping back in time.
"""
from __future__ import annotations

from collections import deque


class ClockOffsetEstimator:
    """Sliding-window minimum of ``host - sensor`` time.

    Args:
        window_ns: length of the window in sensor time.
    """

    def __init__(self, window_ns: int = 2_000_000_000):
        if window_ns <= 0:
            raise ValueError(f"window_ns must be positive, got {window_ns}")
        self._window_ns = int(window_ns)
        self._candidates: deque[tuple[int, int]] = deque()  # (sensor_ns, offset_ns), offsets rising
        self._last_sensor_ns: int | None = None
        self._last_out_ns: int | None = None
        self.resets = 0

    def reset(self) -> None:
        self._candidates.clear()
        self._last_sensor_ns = None

    @property
    def offset_ns(self) -> int | None:
        """Current estimate of ``host - sensor``, or None before the first sample."""
        return self._candidates[0][1] if self._candidates else None

    def update(self, sensor_ns: int, host_ns: int) -> int:
        """Add one observation; return the sample's time on the host clock."""
        last = self._last_sensor_ns
        if last is not None and (sensor_ns < last or sensor_ns - last > self._window_ns):
            self.reset()
            self.resets += 1
        self._last_sensor_ns = sensor_ns
        offset = host_ns - sensor_ns
        cand = self._candidates
        while cand and cand[-1][1] >= offset:
            cand.pop()
        cand.append((sensor_ns, offset))
        horizon = sensor_ns - self._window_ns
        while cand[0][0] < horizon:
            cand.popleft()
        out = sensor_ns + cand[0][1]
        if self._last_out_ns is not None and out <= self._last_out_ns:
            out = self._last_out_ns + 1
        self._last_out_ns = out
        return out
