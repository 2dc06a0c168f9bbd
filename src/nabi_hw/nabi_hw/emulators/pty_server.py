"""Pseudo-terminal plumbing shared by the device emulators.

:class:`PtyLink` makes a pty and exposes its slave at a fixed symlink path, so a driver opens
"the device" by a stable name; *unplug* removes the link and closes the pty (the driver's open
fd then fails with EIO, as with a pulled USB adapter) and *replug* makes a new pty behind the
same link. The emulator keeps its own slave fd open, so a driver closing and reopening the port
does not hang up the pty, and sets the slave raw at once, so nothing is echoed.

:class:`PtyEmulator` is the event loop: one thread (or the main thread of an emulator
subprocess) selects on the master, hands bytes to the device model, and sends replies through a
:class:`FaultInjector` (corrupted, dropped and late replies; a port that vanishes and returns),
all seeded. Master writes are non-blocking: when no one reads the port, output is dropped like
on a real line instead of blocking the emulator.
"""
from __future__ import annotations

import errno
import fcntl
import heapq
import json
import os
import queue
import random
import select
import struct
import threading
import time
import traceback
import tty
from collections.abc import Callable
from dataclasses import dataclass

_TCGETS2 = 0x802C542A
"""ioctl reading ``struct termios2`` (Linux), whose c_ospeed holds the baud rate in bit/s."""


def tty_baudrate(fd: int) -> int | None:
    """The baud rate the other end configured on a tty, or None where it cannot be read."""
    buf = bytearray(44)
    try:
        fcntl.ioctl(fd, _TCGETS2, buf)
    except OSError:
        return None
    return struct.unpack_from("<I", buf, 40)[0]


class PtyLink:
    """A pty whose slave is reachable at ``link_path`` (a symlink to ``/dev/pts/N``)."""

    def __init__(self, link_path: str):
        if not link_path:
            raise ValueError("link_path must be a path")
        self.link_path = os.path.abspath(link_path)
        self.master_fd: int | None = None
        self.slave_fd: int | None = None
        self.slave_name: str | None = None

    @property
    def is_open(self) -> bool:
        return self.master_fd is not None

    def open(self) -> None:
        if self.is_open:
            return
        if os.path.lexists(self.link_path) and not os.path.islink(self.link_path):
            raise ValueError(f"{self.link_path} exists and is not a symlink; refusing to replace")
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        name = os.ttyname(slave)
        tmp = f"{self.link_path}.{os.getpid()}.{threading.get_ident()}.tmp"
        try:
            os.symlink(name, tmp)
            os.replace(tmp, self.link_path)
        except OSError:
            os.close(master)
            os.close(slave)
            if os.path.lexists(tmp):
                os.unlink(tmp)
            raise
        self.master_fd, self.slave_fd, self.slave_name = master, slave, name

    def close(self) -> None:
        """Remove the link (if still ours) and close both ends."""
        if self.slave_name is not None:
            try:
                if os.readlink(self.link_path) == self.slave_name:
                    os.unlink(self.link_path)
            except OSError:
                pass
        for fd in (self.master_fd, self.slave_fd):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.master_fd = self.slave_fd = self.slave_name = None

    def host_baudrate(self) -> int | None:
        return tty_baudrate(self.slave_fd) if self.slave_fd is not None else None


@dataclass(frozen=True)
class FaultConfig:
    """Fault injection on an emulator's output, all probabilities per outgoing message.

    Attributes:
        corrupt_probability: flip one random bit of one random byte of the message.
        drop_probability: do not send the message.
        late_probability: send it ``late_delay_s`` later.
        vanish_rate_hz: mean rate of unplug events (Poisson); each lasts ``vanish_duration_s``.
        seed: seeds every random choice.
    """

    corrupt_probability: float = 0.0
    drop_probability: float = 0.0
    late_probability: float = 0.0
    late_delay_s: float = 0.01
    vanish_rate_hz: float = 0.0
    vanish_duration_s: float = 0.2
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("corrupt_probability", "drop_probability", "late_probability"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} {p} not in [0, 1]")
        if self.late_delay_s < 0 or self.vanish_rate_hz < 0 or self.vanish_duration_s < 0:
            raise ValueError("delays and rates must be >= 0")


class FaultInjector:
    """Applies a :class:`FaultConfig`; counts what it did."""

    def __init__(self, config: FaultConfig):
        self.config = config
        self._rng = random.Random(config.seed)
        self.corrupted = 0
        self.dropped = 0
        self.delayed = 0
        self.vanished = 0

    def outgoing(self, data: bytes) -> tuple[bytes | None, float]:
        """``(bytes to send or None, delay_s)``."""
        cfg = self.config
        rng = self._rng
        if cfg.drop_probability and rng.random() < cfg.drop_probability:
            self.dropped += 1
            return None, 0.0
        if cfg.corrupt_probability and data and rng.random() < cfg.corrupt_probability:
            self.corrupted += 1
            b = bytearray(data)
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
            data = bytes(b)
        if cfg.late_probability and rng.random() < cfg.late_probability:
            self.delayed += 1
            return data, cfg.late_delay_s
        return data, 0.0

    def next_vanish_in_s(self) -> float | None:
        if not self.config.vanish_rate_hz:
            return None
        return self._rng.expovariate(self.config.vanish_rate_hz)

    def garble(self, n: int) -> bytes:
        """n random bytes: what arrives at the wrong baud rate."""
        return bytes(self._rng.getrandbits(8) for _ in range(n))


class PtyEmulator:
    """Event loop of a device emulator on a :class:`PtyLink`.

    Subclasses implement :meth:`on_bytes` (input from the host) and may implement
    :meth:`on_tick` (time-driven output; returns the next time it wants to run) and
    :meth:`snapshot` (JSON-able state for ``--state-file``). Use as a context manager or with
    :meth:`start`/:meth:`stop` (thread), or call :meth:`serve` in a process's main thread.
    """

    tick_s = 0.005

    def __init__(self, link_path: str, faults: FaultConfig | None = None,
                 state_file: str | None = None, state_period_s: float = 0.1):
        self.link = PtyLink(link_path)
        self.faults = FaultInjector(faults or FaultConfig())
        self.lock = threading.RLock()
        """Held while the model changes; take it to read the model from another thread."""
        self._calls: queue.SimpleQueue = queue.SimpleQueue()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._loop_ident: int | None = None
        self._delayed: list[tuple[float, int, bytes]] = []
        self._seq = 0
        self._replug_at: float | None = None
        self._vanish_at: float | None = None
        self._state_file = state_file
        self._state_period_s = state_period_s
        self._next_state_s = 0.0
        self.bytes_in = 0
        self.bytes_out = 0
        self.output_dropped = 0
        self.plugged = False
        self._driven = False
        self.internal_errors: list[str] = []
        """Exceptions the device model raised (the loop survives them; tests assert none)."""

    # ------------------------------------------------------------------ hooks

    def on_bytes(self, data: bytes, now: float) -> None:
        raise NotImplementedError

    def on_tick(self, now: float) -> float | None:
        return None

    def on_plug(self, now: float) -> None:
        """Called after (re)plugging."""

    def snapshot(self) -> dict:
        return {}

    # ------------------------------------------------------------------ output

    def send(self, data: bytes, now: float, faults: bool = True) -> None:
        """Send bytes to the host, through fault injection unless ``faults`` is False."""
        delay = 0.0
        if faults:
            data, delay = self.faults.outgoing(data)
            if data is None:
                return
        if delay > 0:
            self.schedule(data, now + delay)
        else:
            self._write(data)

    def schedule(self, data: bytes, at_s: float) -> None:
        """Send bytes at monotonic time ``at_s`` (late replies; delayed device answers)."""
        self._seq += 1
        heapq.heappush(self._delayed, (at_s, self._seq, data))
        self.wake()

    def _write(self, data: bytes) -> None:
        fd = self.link.master_fd
        if fd is None:
            self.output_dropped += len(data)
            return
        data = self.transform_output(data)
        try:
            n = os.write(fd, data)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EIO):
                raise
            n = 0
        self.bytes_out += n
        if n < len(data):
            self.output_dropped += len(data) - n

    def transform_output(self, data: bytes) -> bytes:
        """Last change to bytes on their way out (the VN-100 garbles at a wrong baud)."""
        return data

    # ------------------------------------------------------------------ control

    @property
    def link_path(self) -> str:
        return self.link.link_path

    def wake(self) -> None:
        if self._driven:
            return  # an outer loop drives this emulator and knows its deadlines
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass

    def call_soon(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` in the loop (safe from other threads and signal handlers)."""
        self._calls.put(fn)
        self.wake()

    def _call_and_wait(self, fn: Callable[[], None], timeout_s: float = 2.0) -> None:
        if self._thread is None or threading.get_ident() == self._loop_ident:
            with self.lock:
                fn()
            return
        done = threading.Event()

        def run() -> None:
            try:
                fn()
            finally:
                done.set()

        self.call_soon(run)
        if not done.wait(timeout_s):
            raise TimeoutError("emulator loop did not answer")

    def unplug(self) -> None:
        """Remove the port (link and pty) until :meth:`replug`."""
        self._call_and_wait(self._do_unplug)

    def replug(self) -> None:
        """Bring the port back at the same link path (a new pty)."""
        self._call_and_wait(self._do_replug)

    def _do_unplug(self) -> None:
        self.link.close()
        self.plugged = False
        self._delayed.clear()

    def _do_replug(self) -> None:
        if not self.plugged:
            self.link.open()
            self.plugged = True
            self.on_plug(time.monotonic())

    def start(self) -> "PtyEmulator":
        """Open the port and run the loop in a daemon thread."""
        if self._thread is not None:
            return self
        with self.lock:
            self._do_replug()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=type(self).__name__, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the loop, remove the link, close everything."""
        self._stop.set()
        self.wake()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        with self.lock:
            self._do_unplug()
        self._close_wake_pipe()
        if self._state_file:
            try:
                os.unlink(self._state_file)
            except OSError:
                pass

    def __enter__(self) -> "PtyEmulator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def serve(self) -> None:
        """Run the loop in the calling thread until :meth:`request_stop`."""
        with self.lock:
            self._do_replug()
        self._run()

    # ------------------------------------------------------------------ driven by an outer loop

    def open_driven(self) -> None:
        """Open the port for an outer loop that drives this emulator with :meth:`service`
        (several emulators and a physics model in one thread: the hardware-in-the-loop world)
        instead of a thread of its own."""
        self._driven = True
        with self.lock:
            self._do_replug()

    def service(self, readable, now: float) -> float:
        """One turn of the loop: take the bytes of the master (if its fd is in ``readable``),
        send what is due, run :meth:`on_tick`. Returns the monotonic time of the next turn it
        needs (a reply due, its tick)."""
        next_tick = self._step(self.link.master_fd, readable, now)
        due = now + self.tick_s
        if next_tick is not None and next_tick < due:
            due = next_tick
        if self._delayed and self._delayed[0][0] < due:
            due = self._delayed[0][0]
        return due

    def close_driven(self) -> None:
        with self.lock:
            self._do_unplug()
        self._close_wake_pipe()

    def _close_wake_pipe(self) -> None:
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._wake_r = self._wake_w = -1

    def request_stop(self) -> None:
        """Ask the loop to end (safe from signal handlers)."""
        self._stop.set()
        self.wake()

    # ------------------------------------------------------------------ loop

    def _run(self) -> None:
        self._loop_ident = threading.get_ident()
        now = time.monotonic()
        nv = self.faults.next_vanish_in_s()
        self._vanish_at = None if nv is None else now + nv
        next_tick: float | None = now
        while not self._stop.is_set():
            while True:
                try:
                    fn = self._calls.get_nowait()
                except queue.Empty:
                    break
                with self.lock:
                    fn()
            now = time.monotonic()
            deadlines = [now + self.tick_s]
            if next_tick is not None:
                deadlines.append(next_tick)
            if self._delayed:
                deadlines.append(self._delayed[0][0])
            for t in (self._replug_at, self._vanish_at):
                if t is not None:
                    deadlines.append(t)
            timeout = max(0.0, min(deadlines) - now)
            fds = [self._wake_r]
            master = self.link.master_fd
            if master is not None:
                fds.append(master)
            try:
                readable, _, _ = select.select(fds, [], [], timeout)
            except (OSError, ValueError):
                readable = []
            now = time.monotonic()
            if self._wake_r in readable:
                try:
                    while os.read(self._wake_r, 4096):
                        pass
                except OSError:
                    pass
            with self.lock:
                try:
                    next_tick = self._step(master, readable, now)
                except Exception as exc:  # a model bug must not silently kill the loop
                    next_tick = now + self.tick_s
                    if len(self.internal_errors) < 100:
                        self.internal_errors.append(f"{type(exc).__name__}: {exc}")
                        traceback.print_exc()

    def _step(self, master: int | None, readable: list, now: float) -> float | None:
        if master is not None and master in readable and master == self.link.master_fd:
            try:
                data = os.read(master, 65536)
            except OSError:
                data = b""
            if data:
                self.bytes_in += len(data)
                self.on_bytes(data, now)
        while self._delayed and self._delayed[0][0] <= now:
            _, _, data = heapq.heappop(self._delayed)
            self._write(data)
        self._fault_schedule(now)
        next_tick = self.on_tick(now)
        if self._state_file and now >= self._next_state_s:
            self._next_state_s = now + self._state_period_s
            self._dump_state()
        return next_tick

    def _fault_schedule(self, now: float) -> None:
        if self._replug_at is not None and now >= self._replug_at:
            self._replug_at = None
            self._do_replug()
            nv = self.faults.next_vanish_in_s()
            self._vanish_at = None if nv is None else now + nv
        if self._vanish_at is not None and now >= self._vanish_at and self.plugged:
            self._vanish_at = None
            self.faults.vanished += 1
            self._do_unplug()
            self._replug_at = now + self.faults.config.vanish_duration_s

    def _dump_state(self) -> None:
        tmp = f"{self._state_file}.tmp"
        try:
            with open(tmp, "w") as f:
                json.dump(self.snapshot(), f)
            os.replace(tmp, self._state_file)
        except OSError:
            pass

    def fault_counts(self) -> dict:
        f = self.faults
        return {"corrupted": f.corrupted, "dropped": f.dropped, "delayed": f.delayed,
                "vanished": f.vanished}


def add_fault_arguments(parser) -> None:
    """argparse options shared by the emulator CLIs."""
    parser.add_argument("--link", required=True, help="symlink path at which the port appears")
    parser.add_argument("--corrupt-probability", type=float, default=0.0)
    parser.add_argument("--drop-probability", type=float, default=0.0)
    parser.add_argument("--late-probability", type=float, default=0.0)
    parser.add_argument("--late-delay-s", type=float, default=0.01)
    parser.add_argument("--vanish-rate-hz", type=float, default=0.0)
    parser.add_argument("--vanish-duration-s", type=float, default=0.2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--state-file", default=None,
                        help="write the device state as JSON here, every --state-period-s")
    parser.add_argument("--state-period-s", type=float, default=0.1)


def faults_from_args(args) -> FaultConfig:
    return FaultConfig(args.corrupt_probability, args.drop_probability, args.late_probability,
                       args.late_delay_s, args.vanish_rate_hz, args.vanish_duration_s, args.seed)


def run_cli(emulator: PtyEmulator) -> int:
    """Serve until SIGTERM/SIGINT; SIGUSR1 unplugs, SIGUSR2 replugs. Prints ``ready <link>``."""
    import signal
    import sys

    signal.signal(signal.SIGTERM, lambda *_: emulator.request_stop())
    signal.signal(signal.SIGINT, lambda *_: emulator.request_stop())
    signal.signal(signal.SIGUSR1, lambda *_: emulator.call_soon(emulator._do_unplug))
    signal.signal(signal.SIGUSR2, lambda *_: emulator.call_soon(emulator._do_replug))
    with emulator.lock:
        emulator._do_replug()
    print(f"ready {emulator.link_path}", flush=True)
    try:
        emulator.serve()
    finally:
        emulator.stop()
    sys.stdout.flush()
    return 0
