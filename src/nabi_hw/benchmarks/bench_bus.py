"""Benchmarks of the hardware drivers (issue 8).

(a) bus cycles per second per chain against the BEAR emulator on a pty (3 actuators; bulk read
    of present position, velocity, iq; bulk write of goal position and feed-forward goal iq),
    the emulator running as its own process so it does not share the driver's interpreter;
    median over several runs;
(b) the driver's own software time per cycle (encode the request, decode the 3 replies,
    bookkeeping: statistics, latency ring, reading object) against an in-memory byte source
    that answers instantly with the canned replies, median and p99; target <= 15 us. Also with
    direct-force gains written every cycle (3 WRITE_CFG packets riding along);
(c) VN-100 parse time per packet: the stream parser alone, and the driver's read path
    (parse + clock offset + statistics) on a burst of packets.

Prints a markdown table and one JSON line. ``--quick`` shortens every measurement.

    PYTHONPATH=src/nabi_msgs:src/nabi_hw .venv/bin/python src/nabi_hw/benchmarks/bench_bus.py
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

from nabi_hw.core import vn100_protocol as vn
from nabi_hw.drivers.bear_bus import BearBus
from nabi_hw.drivers.transport import ScriptedTransport
from nabi_hw.drivers.vn100 import Vn100

PKG = Path(__file__).resolve().parents[1]

IDS = (1, 2, 3)
GOAL_RAD = [0.1, -0.2, 0.3]
IQ_A = [0.5, -0.5, 0.0]


def percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def bench_pty_cycles(runs: int, run_s: float) -> dict:
    """(a) cycles per second per chain, emulator in a subprocess."""
    import select
    import signal
    import subprocess

    with tempfile.TemporaryDirectory(prefix="nabi_bench_") as d:
        link = os.path.join(d, "chain")
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(PKG), str(PKG.parent / "nabi_msgs"),
                                             env.get("PYTHONPATH", "")])
        proc = subprocess.Popen([sys.executable, "-m", "nabi_hw.emulators.bear", "--link", link,
                                 "--ids", *map(str, IDS)], stdout=subprocess.PIPE, env=env)
        try:
            r, _, _ = select.select([proc.stdout], [], [], 15)
            if not r or not proc.stdout.readline().startswith(b"ready"):
                raise RuntimeError("emulator did not start")
            bus = BearBus(link, IDS, reply_timeout_s=0.002, retries=1)
            bus.open()
            try:
                for _ in range(200):  # warm-up
                    bus.cycle(GOAL_RAD, IQ_A)
                rates = []
                for _ in range(runs):
                    n = 0
                    t0 = time.perf_counter()
                    t_end = t0 + run_s
                    while True:
                        bus.cycle(GOAL_RAD, IQ_A)
                        n += 1
                        if n % 64 == 0 and time.perf_counter() >= t_end:
                            break
                    rates.append(n / (time.perf_counter() - t0))
                s = bus.statistics()
            finally:
                bus.close()
        finally:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            proc.stdout.close()
    return {"cycles_per_s_median": statistics.median(rates), "cycles_per_s_runs": rates,
            "complete_fraction": s.complete_cycles / max(1, s.cycles), "timeouts": s.timeouts,
            "latency_p50_us": (s.latency_p50_s or 0) * 1e6,
            "latency_p99_us": (s.latency_p99_s or 0) * 1e6}


def _memory_bus(with_gains: bool) -> tuple[BearBus, callable]:
    bulk_probe = BearBus("<memory>", IDS)  # only to build the canned replies from its layout
    layout = bulk_probe._bulk
    replies = b"".join(layout.encode_reply(i, (0.1 * i, 0.01 * i, 0.2 * i)) for i in IDS)
    transport = ScriptedTransport(lambda request: replies)
    bus = BearBus("<memory>", IDS, transport_factory=lambda *a: transport)
    bus.open()
    if with_gains:
        # gains that change every cycle (the worst case: a gain schedule), 3 WRITE_CFG packets
        kp = [[5.0 + 0.001 * k] * 3 for k in range(64)]
        kd = [[0.2 + 0.0001 * k] * 3 for k in range(64)]
        counter = [0]

        def step():
            k = counter[0] = (counter[0] + 1) & 63
            bus.set_gains({"p_gain_force": kp[k], "d_gain_force": kd[k]}, repeats=1)
            return bus.cycle(GOAL_RAD, IQ_A)
    else:
        def step():
            return bus.cycle(GOAL_RAD, IQ_A)
    return bus, step


def bench_software_time(cycles: int, with_gains: bool = False) -> dict:
    """(b) driver software time per cycle, in-memory byte source."""
    bus, step = _memory_bus(with_gains)
    for _ in range(2000):
        step()
    assert step().all_fresh
    clock = time.perf_counter_ns
    samples = []
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for _ in range(cycles):
            t0 = clock()
            step()
            samples.append(clock() - t0)
    finally:
        if gc_was:
            gc.enable()
    s = bus.statistics()
    assert s.complete_cycles == s.cycles
    # what of it is pure protocol: encode and fast-path decode alone
    layout = bus._bulk
    replies = b"".join(layout.encode_reply(i, (0.1 * i, 0.01 * i, 0.2 * i)) for i in IDS)
    n = min(cycles, 20000)
    t0 = clock()
    for _ in range(n):
        layout.encode(GOAL_RAD, IQ_A)
    enc = (clock() - t0) / n
    t0 = clock()
    for _ in range(n):
        layout.decode(replies)
    dec = (clock() - t0) / n
    return {"median_us": statistics.median(samples) / 1e3,
            "p99_us": percentile(samples, 0.99) / 1e3,
            "mean_us": statistics.fmean(samples) / 1e3,
            "encode_us": enc / 1e3, "decode_us": dec / 1e3}


def bench_vn100(packets: int) -> dict:
    """(c) VN-100 parse time per packet."""
    cfg = vn.BinaryOutputConfig(rate_hz=800)
    layout = cfg.layout()
    pkts = [layout.encode({"time_startup_ns": 1_250_000 * k, "quaternion_xyzw": (0, 0, 0, 1),
                           "angular_rate_rad_per_s": (0.1, 0.2, 0.3),
                           "accel_m_per_s2": (0.0, 0.0, -9.81)}) for k in range(1, 1001)]
    parser = vn.Vn100StreamParser()
    clock = time.perf_counter_ns
    samples = []
    for k in range(packets):
        p = pkts[k % 1000]
        t0 = clock()
        parser.feed(p)
        samples.append(clock() - t0)
    # driver path: bursts of 8 packets per read (as USB delivers them), per packet
    stream = b"".join(pkts)
    transport = ScriptedTransport(lambda request: b"")
    imu = Vn100("<memory>", output=cfg, transport_factory=lambda *a: transport)
    imu._transport, imu._ready, imu._ever_opened = transport, True, True  # no negotiation
    imu._last_packet_ns = time.monotonic_ns()
    burst = 8
    per_packet = []
    total = 0
    for k in range(0, packets, burst):
        off = (k % 1000) * len(pkts[0])
        chunk = stream[off:off + burst * len(pkts[0])]
        transport.feed(chunk)
        t0 = clock()
        got = imu.read()
        dt = clock() - t0
        if got:
            per_packet.append(dt / len(got))
            total += len(got)
    return {"parser_median_us": statistics.median(samples) / 1e3,
            "parser_p99_us": percentile(samples, 0.99) / 1e3,
            "driver_read_median_us_per_packet": statistics.median(per_packet) / 1e3,
            "packet_bytes": len(pkts[0])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short runs (CI smoke)")
    ap.add_argument("--no-pty", action="store_true", help="skip (a)")
    args = ap.parse_args(argv)
    runs, run_s, cycles, packets = (3, 0.3, 20_000, 20_000) if args.quick else \
        (7, 1.0, 200_000, 200_000)
    result = {"machine": platform.processor() or platform.machine(),
              "python": platform.python_version(), "quick": args.quick}
    if not args.no_pty:
        result["pty_bus"] = bench_pty_cycles(runs, run_s)
    result["software"] = bench_software_time(cycles)
    result["software_with_gains"] = bench_software_time(cycles // 2, with_gains=True)
    result["vn100"] = bench_vn100(packets)

    rows = []
    if "pty_bus" in result:
        a = result["pty_bus"]
        rows.append(("(a) bus cycles/s per chain, pty emulator (median of "
                     f"{runs} x {run_s:g} s)", f"{a['cycles_per_s_median']:.0f} Hz",
                     f"round trip p50 {a['latency_p50_us']:.0f} us, p99 "
                     f"{a['latency_p99_us']:.0f} us; complete {a['complete_fraction']:.4f}"))
    b = result["software"]
    rows.append(("(b) driver software time per cycle (3 act., R3/W2)",
                 f"median {b['median_us']:.2f} us, p99 {b['p99_us']:.2f} us",
                 f"encode {b['encode_us']:.2f} us, decode {b['decode_us']:.2f} us; "
                 f"target <= 15 us"))
    g = result["software_with_gains"]
    rows.append(("(b') same + direct-force gains changed and written every cycle",
                 f"median {g['median_us']:.2f} us, p99 {g['p99_us']:.2f} us", ""))
    c = result["vn100"]
    rows.append(("(c) VN-100 parse per packet (54 B, 4 fields)",
                 f"parser median {c['parser_median_us']:.2f} us, p99 {c['parser_p99_us']:.2f} us",
                 f"driver read path {c['driver_read_median_us_per_packet']:.2f} us/packet"))
    print("| measurement | result | notes |")
    print("|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
