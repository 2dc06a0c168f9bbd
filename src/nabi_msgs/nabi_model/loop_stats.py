"""Deadline accounting of one loop, and what the hypervisor took from the machine. No ROS.

LoopStats keeps the deadline accounting of a loop that owns a period: ticks, overruns (a tick
more than 1.5 periods after the previous one), the longest gap, ticks per second of wall time,
and a latency histogram (LogHistogram: whole-run p50, p99, max without keeping every sample).
StealWatch reads each vCPU's steal counter, so that a benchmark can say which of a loop's gaps
the host took. Moved here from nabi_model.realtime (which still exports all three): that module
holds what a process asks of the OS, this one what a loop measures of itself.
"""
from __future__ import annotations

import bisect
import math
import os
import threading
import time

import numpy as np


class StealWatch:
    """What the hypervisor took from each of this virtual machine's CPUs: the steal counters
    of /proc/stat (time a vCPU was ready but the host ran something else), read by a thread every
    period_s, on CLOCK_MONOTONIC.

    Nothing inside the machine holds a SCHED_FIFO 99 thread for 100 ms; a steal of the vCPU it
    runs on does. On the 2-vCPU dev machines, a FIFO 99 thread waking every 1 ms on each CPU was
    late by about 100 ms (99.7-116.6 ms) eleven times in 170 s, ten of them with a 100 ms step of
    that CPU's steal counter (docs/BENCHMARKS.md, session 19): the "100 ms stall" of the loops. A
    benchmark keeps one of these beside the graph and says which of a loop's gaps the host took.

    The counters count in clock ticks (10 ms here): stalls() finds steps of at least min_s.
    """

    def __init__(self, period_s: float = 0.02, path: str = "/proc/stat", clock=time.monotonic):
        if not period_s > 0:
            raise ValueError(f"StealWatch: period_s must be > 0, got {period_s}")
        self.period_s = period_s
        self._path = path
        self._clock = clock
        self._tick_s = 1.0 / os.sysconf("SC_CLK_TCK")
        self.samples: list[tuple[float, tuple[float, ...]]] = []  # (time, steal per CPU [s])
        self._stop = None
        self._thread = None

    def sample(self) -> tuple[float, tuple[float, ...]]:
        """One reading: (CLOCK_MONOTONIC time, each CPU's steal so far [s]), kept."""
        with open(self._path) as f:
            steal = tuple(int(line.split()[8]) * self._tick_s for line in f
                          if line.startswith("cpu") and line[3:4].isdigit())
        reading = (self._clock(), steal)
        self.samples.append(reading)
        return reading

    def start(self) -> "StealWatch":
        self._stop = threading.Event()
        self.sample()

        def run():
            while not self._stop.wait(self.period_s):
                self.sample()
        self._thread = threading.Thread(target=run, name="steal_watch", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None
            self.sample()

    def cpus(self) -> int:
        return len(self.samples[0][1]) if self.samples else 0

    def total_s(self) -> tuple[float, ...]:
        """Each CPU's steal over the watch."""
        if len(self.samples) < 2:
            return tuple(0.0 for _ in range(self.cpus()))
        return tuple(b - a for a, b in zip(self.samples[0][1], self.samples[-1][1]))

    def stolen_s(self, t0_s: float, t1_s: float) -> tuple[float, ...]:
        """Each CPU's steal between the last reading at or before t0_s and the first at or
        after t1_s (so at least what was stolen in [t0_s, t1_s], up to a period more)."""
        if len(self.samples) < 2 or not t1_s >= t0_s:
            return tuple(0.0 for _ in range(self.cpus()))
        times = [t for t, _ in self.samples]
        i = max(bisect.bisect_right(times, t0_s) - 1, 0)
        j = min(bisect.bisect_left(times, t1_s), len(times) - 1)
        return tuple(b - a for a, b in zip(self.samples[i][1], self.samples[j][1]))

    def stalls(self, min_s: float = 0.05) -> list[tuple[int, float, float, float]]:
        """(cpu, first reading, last reading, stolen [s]) for each run of consecutive readings
        in which a CPU's steal grew, that grew by at least min_s in all."""
        found = []
        for cpu in range(self.cpus()):
            start, stolen = None, 0.0
            for (ta, a), (tb, b) in zip(self.samples, self.samples[1:]):
                step = b[cpu] - a[cpu]
                if step > 0:
                    start = ta if start is None else start
                    stolen += step
                    end = tb
                elif start is not None:
                    if stolen >= min_s - 1e-9:
                        found.append((cpu, start, end, stolen))
                    start, stolen = None, 0.0
            if start is not None and stolen >= min_s - 1e-9:
                found.append((cpu, start, end, stolen))
        return sorted(found, key=lambda s: s[1])


class LogHistogram:
    """Whole-run percentiles of a positive quantity (seconds) without keeping the samples:
    log-spaced bins from 1 us to 10 s, each 2 % wide. Adding a sample allocates nothing."""
    BIN_RATIO = 1.02
    LOW_S = 1e-6

    def __init__(self):
        self._log_ratio = math.log(self.BIN_RATIO)
        self._bins = np.zeros(int(math.log(10.0 / self.LOW_S) / self._log_ratio) + 2, np.int64)
        self.count = 0
        self.max_s = 0.0

    def add(self, x_s: float) -> None:
        if not x_s >= 0:
            return
        k = 0 if x_s <= self.LOW_S else int(math.log(x_s / self.LOW_S) / self._log_ratio) + 1
        self._bins[min(k, len(self._bins) - 1)] += 1
        self.count += 1
        if x_s > self.max_s:
            self.max_s = x_s

    def percentile_s(self, q: float) -> float:
        """Upper edge of the bin holding the q-th percentile (within 2 %); nan if empty."""
        if not self.count:
            return math.nan
        k = int(np.searchsorted(np.cumsum(self._bins), q / 100.0 * self.count, side="left"))
        return min(self.LOW_S * self.BIN_RATIO ** k, self.max_s)


class LoopStats:
    """Deadline accounting of a loop with a period (wall clock, seconds).

    tick(now_s) once per iteration; busy(seconds) with the compute time of an iteration;
    latency(seconds) per answered sample (what the loop's latency means is the loop's to say:
    state-to-command at the simulator, receive-to-publish in a node). Overrun: a tick more than
    1.5 periods after the previous one (the loop missed at least one deadline). Percentiles are
    over the whole run (LogHistogram). The nodes tick on CLOCK_MONOTONIC (time.monotonic or
    time.perf_counter, the same clock in every process of the computer), so the end of the longest
    gap (longest_gap_end_s) can be laid beside what the machine did then (StealWatch).
    """

    def __init__(self, period_s: float):
        if not (math.isfinite(period_s) and period_s > 0):
            raise ValueError(f"LoopStats: period_s must be > 0, got {period_s}")
        self.period_s = period_s
        self.ticks = 0
        self.overruns = 0
        self.longest_gap_s = 0.0
        self.longest_gap_end_s = math.nan
        self._first_s = self._last_s = math.nan
        self.latencies = LogHistogram()
        self.busy_times = LogHistogram()

    def tick(self, now_s: float) -> None:
        if self.ticks:
            gap = now_s - self._last_s
            if gap > 1.5 * self.period_s:
                self.overruns += 1
            if gap > self.longest_gap_s:
                self.longest_gap_s = gap
                self.longest_gap_end_s = now_s
        else:
            self._first_s = now_s
        self._last_s = now_s
        self.ticks += 1

    def latency(self, latency_s: float) -> None:
        self.latencies.add(latency_s)

    def busy(self, busy_s: float) -> None:
        self.busy_times.add(busy_s)

    def ticks_per_wall_s(self) -> float:
        if self.ticks < 2 or not self._last_s > self._first_s:
            return math.nan
        return (self.ticks - 1) / (self._last_s - self._first_s)

    def values(self) -> dict[str, str]:
        """The figures as diagnostics key/values (the keys `nabi report` reads: loop_*)."""
        def ms(x):
            return "" if not math.isfinite(x) else f"{x * 1e3:.3f}"
        lat, busy, rate = self.latencies, self.busy_times, self.ticks_per_wall_s()
        return {"loop_period_ms": ms(self.period_s), "loop_ticks": str(self.ticks),
                "loop_overruns": str(self.overruns),
                "loop_overrun_pct": f"{100.0 * self.overruns / max(self.ticks - 1, 1):.3f}",
                "loop_longest_gap_ms": ms(self.longest_gap_s),
                "loop_longest_gap_end_s": "" if math.isnan(self.longest_gap_end_s) else f"{self.longest_gap_end_s:.6f}",
                "loop_ticks_per_wall_s": "" if math.isnan(rate) else f"{rate:.1f}",
                "loop_busy_ms_p50": ms(busy.percentile_s(50)), "loop_busy_ms_p99": ms(busy.percentile_s(99)),
                "loop_busy_ms_max": ms(busy.max_s) if busy.count else "",
                "loop_latency_count": str(lat.count),
                "loop_latency_ms_p50": ms(lat.percentile_s(50)),
                "loop_latency_ms_p99": ms(lat.percentile_s(99)),
                "loop_latency_ms_max": ms(lat.max_s) if lat.count else ""}
