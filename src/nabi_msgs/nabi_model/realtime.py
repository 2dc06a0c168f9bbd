"""Real-time treatment of one process, and deadline accounting of one loop. No ROS.

What a real-time robot process asks of the OS (ros2_control's controller manager, the ROS 2
real-time guidance, the dissertation's per-chain processes; ../shared/reference/realtime.md):

- a real-time scheduling class (SCHED_FIFO or SCHED_RR at a priority), so that a loop that
  sleeps until its deadline is woken at once and is not shared out with every other runnable
  job on the machine;
- CPU affinity, so that the loop is not migrated between cores;
- locked memory (mlockall), so that no page of it is ever swapped or faulted in late (not in
  the shipped tables: with MCL_FUTURE the first use of a new mapping faulted all of it in at
  once, and a controller tick once took 50 ms);
- the garbage collector out of the deadline: everything allocated during start-up frozen
  (gc.freeze), automatic collection off, and a small collection run by the loop itself in its
  idle time (IdleCollector);
- shallow idle states: a CPU-latency request of the power-management QoS (/dev/cpu_dma_latency,
  as cyclictest and real-time Linux guides hold it) keeps an idle CPU out of the sleep states
  whose exit would delay the loop's wake-up. Held while the process lives (the kernel drops it
  when the descriptor closes); the request is machine-wide, the smallest of all holders wins.
  At 0 an idle CPU polls instead of halting: on these virtual machines a halted vCPU waits for
  the host to run it again, and the graph's controller overruns fell from 0.14-0.16 % to
  0.03-0.06 % (docs/BENCHMARKS.md, Real time, session 21). It costs power: an idle core no
  longer sleeps.

The request comes from the environment (``NABI_RT``, set per node by the start scripts, or by a
user in front of ``ros2 run``) so that it is applied first thing in the process, before the
middleware starts its threads: they inherit the scheduling class of the thread that creates
them. A request the OS refuses (no privilege) is reported in one line and the process runs on
at normal priority: real time is never required to run.

``NABI_RT`` grammar (words separated by spaces)::

    fifo:80 cpus=1 mlock        SCHED_FIFO priority 80, on CPU 1, memory locked
    rr:20                       SCHED_RR priority 20
    fifo:20 python=other        the middleware's threads at SCHED_FIFO 20, the Python threads
                                (the node's own work) at normal priority: a subscriber that must
                                drain its transport promptly but whose work can wait (estimator)
    other nice=-10              normal scheduling at a higher weight (nice -20..19)
    fifo:80 cpu_latency_us=0    ... and no CPU of the machine sleeps deeper than a wake-up of
                                0 us allows (idle CPUs poll) while the process lives
    other                       normal scheduling (the default when NABI_RT is unset)

The deadline accounting of a loop (LoopStats, LogHistogram) and the hypervisor's steal
(StealWatch) live in nabi_model.loop_stats and are exported here too, where their users import
them from.
"""
from __future__ import annotations

import contextlib
import ctypes
import gc
import os
import threading
import time
from dataclasses import dataclass, field, replace

from nabi_model.errors import ConfigError
from nabi_model.loop_stats import LogHistogram, LoopStats, StealWatch  # noqa: F401 (exported)

ENV_VAR = "NABI_RT"
CPU_LATENCY_DEVICE = "/dev/cpu_dma_latency"   # the PM QoS CPU-latency request (Linux)
POLICIES = {"fifo": "SCHED_FIFO", "rr": "SCHED_RR", "other": "SCHED_OTHER"}
MCL_CURRENT, MCL_FUTURE = 1, 2


@dataclass(frozen=True)
class RealtimeRequest:
    """What a process asks for. policy: fifo, rr or other; priority 1-99 for fifo and rr;
    cpus: the CPUs it may run on (empty: any); lock_memory: mlockall(current | future)."""
    policy: str = "other"
    priority: int = 0
    cpus: tuple[int, ...] = ()
    lock_memory: bool = False
    python_other: bool = False  # after start-up, the Python threads back to SCHED_OTHER
    nice: int = 0               # SCHED_OTHER weight (threads created afterwards inherit it)
    cpu_latency_us: int | None = None  # PM QoS CPU wake-up latency held while alive; None: none

    def __post_init__(self):
        if self.policy not in POLICIES:
            raise ConfigError(ENV_VAR, f"policy {self.policy!r} is not one of {sorted(POLICIES)}")
        if self.policy == "other" and self.priority != 0:
            raise ConfigError(ENV_VAR, "policy other takes no priority")
        if self.policy != "other" and not 1 <= self.priority <= 99:
            raise ConfigError(ENV_VAR, f"priority {self.priority} is not in 1..99")
        if not -20 <= self.nice <= 19:
            raise ConfigError(ENV_VAR, f"nice {self.nice} is not in -20..19")
        if any(c < 0 for c in self.cpus):
            raise ConfigError(ENV_VAR, f"cpus {self.cpus}: a CPU number is negative")
        if self.cpu_latency_us is not None and not 0 <= self.cpu_latency_us <= 2_000_000_000:
            raise ConfigError(ENV_VAR, f"cpu_latency_us {self.cpu_latency_us} is not in 0..2000000000")

    @classmethod
    def parse(cls, text: str) -> "RealtimeRequest":
        """From NABI_RT's grammar (module docstring); a wrong word raises ConfigError."""
        policy, priority, cpus, lock, python_other, nice = "other", 0, (), False, False, 0
        cpu_latency_us = None
        for word in text.split():
            head, _, value = word.partition(":") if ":" in word else word.partition("=")
            if head in POLICIES:
                policy = head
                try:
                    priority = int(value) if value else (0 if head == "other" else 50)
                except ValueError:
                    raise ConfigError(ENV_VAR, f"{word!r}: priority is not an integer") from None
            elif head == "cpus":
                try:
                    cpus = tuple(sorted({int(c) for c in value.split(",") if c}))
                except ValueError:
                    raise ConfigError(ENV_VAR, f"{word!r}: cpus=N[,M...] with integers") from None
                if not cpus:
                    raise ConfigError(ENV_VAR, f"{word!r}: no CPU named")
            elif word == "mlock":
                lock = True
            elif word == "python=other":
                python_other = True
            elif head == "nice":
                try:
                    nice = int(value)
                except ValueError:
                    raise ConfigError(ENV_VAR, f"{word!r}: nice=N with an integer") from None
            elif head == "cpu_latency_us":
                try:
                    cpu_latency_us = int(value)
                except ValueError:
                    raise ConfigError(ENV_VAR, f"{word!r}: cpu_latency_us=N with an integer") from None
            else:
                raise ConfigError(ENV_VAR, f"{word!r} is not fifo:N, rr:N, other, cpus=N[,M], "
                                           "mlock, nice=N, python=other or cpu_latency_us=N")
        return cls(policy, priority, cpus, lock, python_other, nice, cpu_latency_us)

    def text(self) -> str:
        """The NABI_RT form of this request (parse(text()) == self)."""
        words = [self.policy if self.policy == "other" else f"{self.policy}:{self.priority}"]
        if self.cpus:
            words.append("cpus=" + ",".join(str(c) for c in self.cpus))
        if self.lock_memory:
            words.append("mlock")
        if self.python_other:
            words.append("python=other")
        if self.nice:
            words.append(f"nice={self.nice}")
        if self.cpu_latency_us is not None:
            words.append(f"cpu_latency_us={self.cpu_latency_us}")
        return " ".join(words)

    @classmethod
    def from_environment(cls, environ=None) -> "RealtimeRequest":
        text = (os.environ if environ is None else environ).get(ENV_VAR, "").strip()
        return cls.parse(text) if text else cls()


@dataclass
class RealtimeReport:
    """What was asked and what the OS granted; refused: one reason per refused part."""
    request: RealtimeRequest
    policy: str = "SCHED_OTHER"
    priority: int = 0
    cpus: tuple[int, ...] = ()
    memory_locked: bool = False
    python_other: bool = False
    nice: int = 0
    refused: list[str] = field(default_factory=list)
    normal_threads: tuple[str, ...] = ()  # threads put back to SCHED_OTHER (demote_threads)
    cpu_latency: "CpuLatencyHold | None" = None  # the PM QoS request held, if granted

    def line(self) -> str:
        """One line for the log and for diagnostics."""
        granted = f"{self.policy}" + (f" {self.priority}" if self.priority else "")
        granted += f" nice {self.nice}" if self.nice else ""
        granted += f", cpus {','.join(map(str, self.cpus))}" + (", memory locked" if self.memory_locked else "")
        if self.python_other:
            granted = f"middleware threads {granted}; Python threads SCHED_OTHER"
        if self.normal_threads:
            granted += f"; {', '.join(self.normal_threads)} SCHED_OTHER"
        if self.cpu_latency is not None:
            granted += f"; CPU wake-up latency held at {self.cpu_latency.latency_us} us"
        if not self.refused:
            return f"real time: {granted}"
        return f"real time: {granted}; REFUSED: {'; '.join(self.refused)} (running on without it)"


def apply(request: RealtimeRequest, middleware_below: int = 0) -> RealtimeReport:
    """Apply the request to the calling thread (threads created afterwards inherit the
    scheduling class and affinity) and the whole process (memory). Never raises for a refusal.

    middleware_below > 0: the calling thread gets the priority less that much (at least 1), so
    that the threads the middleware creates next inherit it; raise_loop_thread() then gives the
    loop thread the full priority, and the loop preempts its own middleware threads. Measured
    at 1 in the sim graph: no better than 0 (docs/BENCHMARKS.md, Real time), so nodes use 0."""
    report = RealtimeReport(request)
    if request.lock_memory:
        try:
            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
                report.memory_locked = True
            else:
                report.refused.append(f"mlockall: {os.strerror(ctypes.get_errno())}")
        except OSError as exc:
            report.refused.append(f"mlockall: {exc}")
    if request.cpus:
        try:
            os.sched_setaffinity(0, set(request.cpus))
        except (OSError, ValueError) as exc:
            report.refused.append(f"cpus {request.cpus}: {exc}")
    if request.nice:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, request.nice)  # this thread; later ones inherit
        except OSError as exc:
            report.refused.append(f"nice {request.nice}: {exc.strerror or exc}")
    if request.policy != "other":
        policy = getattr(os, POLICIES[request.policy])
        try:
            os.sched_setscheduler(0, policy, os.sched_param(max(1, request.priority - middleware_below)))
        except OSError as exc:
            report.refused.append(f"{POLICIES[request.policy]} {request.priority}: {exc.strerror or exc}")
    if request.cpu_latency_us is not None:
        try:
            report.cpu_latency = CpuLatencyHold(request.cpu_latency_us)
            _HELD.append(report.cpu_latency)  # for the life of the process, whoever keeps the report
        except OSError as exc:
            report.refused.append(f"cpu_latency_us {request.cpu_latency_us}: "
                                  f"{exc.filename or CPU_LATENCY_DEVICE}: {exc.strerror or exc}")
    _describe(report)
    return report


_HELD: list["CpuLatencyHold"] = []

CPU_IDLE_CHOICES = ("poll", "deep")


def with_cpu_idle(text: str, cpu_idle: str) -> str:
    """A NABI_RT text as the start scripts' --cpu-idle asks: 'poll' keeps its cpu_latency_us
    (idle CPUs poll while the loops live), 'deep' drops it (idle CPUs sleep as the OS likes: less
    power, later wake-ups). '' stays ''."""
    if cpu_idle not in CPU_IDLE_CHOICES:
        raise ConfigError("cpu_idle", f"{cpu_idle!r} is not one of {CPU_IDLE_CHOICES}")
    if not text.strip() or cpu_idle == "poll":
        return text
    return replace(RealtimeRequest.parse(text), cpu_latency_us=None).text()


class CpuLatencyHold:
    """A power-management QoS request for the CPUs' wake-up latency, held until close() or the
    end of the process: while it is open no CPU enters an idle state whose exit takes longer
    than `latency_us` (0: idle CPUs poll). The request is machine-wide; the kernel honours the
    smallest of all open requests (Documentation/power/pm_qos_interface.rst). Raises OSError
    where the device is missing or not writable (not root)."""

    def __init__(self, latency_us: int, device: str | None = None):
        self.latency_us = int(latency_us)
        self.device = device or CPU_LATENCY_DEVICE
        self._fd = os.open(self.device, os.O_RDWR)
        try:
            os.write(self._fd, int(self.latency_us).to_bytes(4, "little", signed=True))
        except OSError:
            os.close(self._fd)
            raise

    @property
    def held(self) -> bool:
        return self._fd is not None

    def machine_latency_us(self) -> int:
        """The latency the machine honours now (the smallest request of all holders)."""
        return int.from_bytes(os.pread(self._fd, 4, 0), "little", signed=True)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
            with contextlib.suppress(ValueError):
                _HELD.remove(self)


def raise_loop_thread(report: RealtimeReport) -> RealtimeReport:
    """The calling (loop) thread to the requested priority, after apply(..., middleware_below);
    with python_other, every Python thread (the middleware's are not) to SCHED_OTHER instead."""
    request = report.request
    if request.python_other:
        for thread in threading.enumerate():
            try:
                os.sched_setscheduler(thread.native_id or 0, os.SCHED_OTHER, os.sched_param(0))
            except OSError as exc:
                report.refused.append(f"python threads to SCHED_OTHER: {exc}")
        report.python_other = True
        return report  # the report keeps describing the middleware's threads
    if request.policy != "other" and not any(r.startswith(POLICIES[request.policy]) for r in report.refused):
        try:
            os.sched_setscheduler(0, getattr(os, POLICIES[request.policy]), os.sched_param(request.priority))
        except OSError as exc:
            report.refused.append(f"{POLICIES[request.policy]} {request.priority}: {exc.strerror or exc}")
    _describe(report)
    return report


def demote_threads(prefixes: tuple[str, ...]) -> list[str]:
    """Every thread of this process whose name (/proc/self/task/*/comm) starts with one of
    `prefixes` to SCHED_OTHER, keeping its nice value; returns the names it applies to. For a
    thread that inherited the loop's real-time class but must never hold the loop's core: at
    SCHED_FIFO a thread that spins (or just works) starves every thread of its priority or below
    on that core. Refusals are skipped (the thread keeps its class). A loop that looks again and
    again keeps a ThreadDemoter instead."""
    return ThreadDemoter(prefixes)()


class ThreadDemoter:
    """demote_threads for a loop that looks again and again (the middleware starts threads
    late): a thread's name is read until two looks agree (a new thread names itself as it
    starts), then never again, so that a look is one listing of /proc/self/task. Reading every
    thread's name each second from the loop thread took about 1 ms of its 1 ms period: an overrun
    of the simulator's and the controller's loops once a second (docs/BENCHMARKS.md, session 14)."""

    def __init__(self, prefixes: tuple[str, ...]):
        self.prefixes = prefixes
        self._named: dict[str, str] = {}     # tid -> its name, settled (two looks agreed)
        self._pending: dict[str, str] = {}   # tid -> the name the last look read

    def __call__(self) -> list[str]:
        try:
            tids = os.listdir("/proc/self/task")
        except OSError:
            return []
        alive = set(tids)
        for gone in [t for t in self._named if t not in alive]:
            del self._named[gone]
        names = []
        for tid in sorted(tids, key=int):
            name = self._named.get(tid)
            if name is None:
                try:
                    with open(f"/proc/self/task/{tid}/comm") as f:
                        name = f.read().strip()
                except OSError:
                    continue
                if self._pending.get(tid) == name:
                    self._named[tid] = name
                else:
                    self._pending[tid] = name
            if not name.startswith(self.prefixes):
                continue
            try:
                if os.sched_getscheduler(int(tid)) != os.SCHED_OTHER:
                    os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
                names.append(name)
            except OSError:
                pass
        self._pending = {t: n for t, n in self._pending.items() if t in alive and t not in self._named}
        return names


def run_this_thread_normal(name: str = "") -> bool:
    """The calling thread to SCHED_OTHER (keeping its nice value), named `name` in
    /proc/self/task/*/comm when given (at most 15 bytes). For a thread whose work may wait in a
    real-time process -- the recorder's bag writer, which compresses and writes what its
    real-time consumer queued: at the consumer's priority it would take the core from every
    normal thread for as long as a chunk compresses. A thread may always lower its own class;
    returns False only where the OS refused."""
    if name:
        try:
            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(15, name.encode()[:15], 0, 0, 0)  # PR_SET_NAME
        except (OSError, AttributeError):
            pass
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError:
        return False
    return True


@contextlib.contextmanager
def threads_started_at(request: RealtimeRequest):
    """Threads started inside the block (a middleware's, by rclpy.init and create_node) inherit
    the request's scheduling class; the calling thread gets its own back afterwards. For a
    process whose own work may wait but whose transport must be drained at once (a benchmark's
    operator node). Refusals are ignored: it then runs as before."""
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        if request.policy != "other":
            os.sched_setscheduler(0, getattr(os, POLICIES[request.policy]), os.sched_param(request.priority))
    except OSError:
        pass
    try:
        yield
    finally:
        try:
            os.sched_setscheduler(0, policy, param)
        except OSError:
            pass


def _describe(report: RealtimeReport) -> None:
    """What the calling thread has now."""
    current = os.sched_getscheduler(0)
    report.policy = next((name for name in POLICIES.values() if getattr(os, name) == current), str(current))
    report.priority = os.sched_getparam(0).sched_priority
    report.nice = os.getpriority(os.PRIO_PROCESS, 0)
    report.cpus = tuple(sorted(os.sched_getaffinity(0)))


class IdleCollector:
    """The garbage collector kept out of the deadline.

    start() (once start-up is over): gc.freeze() moves every object allocated so far out of
    collection, and automatic collection is turned off. The loop then calls maybe_collect(slack_s)
    when it has slack_s of idle time before its next deadline: a young-generation collection every
    young_every_s when the slack is at least min_slack_s, and a full one (of what was allocated
    since start-up) every full_every_s when the slack is at least full_min_slack_s. Overdue (ten
    young periods without the slack; a full period late) it collects anyway: memory must not grow
    unbounded. Durations are kept for diagnostics.

    The young period is short so that each collection is small: a collection's cost grows with
    the objects allocated since the last one (about 0.15 us each in the running graph). Every
    0.1 s with 0.4 ms of slack, the simulator (whose idle time after a step is mostly less)
    went a second between collections and then collected 6500 objects in 0.5-1.4 ms: an
    overrun once a second (docs/BENCHMARKS.md, session 14).
    """

    def __init__(self, young_every_s: float = 0.02, full_every_s: float = 10.0,
                 min_slack_s: float = 0.0002, full_min_slack_s: float = 0.0008, clock=time.monotonic):
        if not (young_every_s > 0 and full_every_s > 0 and min_slack_s >= 0 and full_min_slack_s >= 0):
            raise ValueError("IdleCollector: periods must be > 0 and the slacks >= 0")
        self.young_every_s = young_every_s
        self.full_every_s = full_every_s
        self.min_slack_s = min_slack_s
        self.full_min_slack_s = full_min_slack_s
        self._clock = clock
        self.active = False
        self.collections = 0
        self.full_collections = 0
        self.longest_s = 0.0
        self._next_young = self._next_full = 0.0

    def start(self) -> None:
        gc.collect()
        gc.freeze()
        gc.disable()
        now = self._clock()
        self._next_young, self._next_full = now + self.young_every_s, now + self.full_every_s
        self.active = True

    def stop(self) -> None:
        if self.active:
            gc.enable()
            self.active = False

    def maybe_collect(self, slack_s: float) -> bool:
        """Collect if one is due and slack_s (idle time before the deadline) allows; True if
        it did."""
        if not self.active:
            return False
        now = self._clock()
        if now < self._next_young:
            return False
        overdue = now > self._next_young + self.young_every_s * 10
        if slack_s < self.min_slack_s and not overdue:
            return False
        full = now >= self._next_full and (slack_s >= self.full_min_slack_s
                                           or now > self._next_full + self.full_every_s)
        gc.collect(2 if full else 0)
        done = self._clock()
        self.longest_s = max(self.longest_s, done - now)
        self.collections += 1
        self._next_young = done + self.young_every_s
        if full:
            self.full_collections += 1
            self._next_full = done + self.full_every_s
        return True
