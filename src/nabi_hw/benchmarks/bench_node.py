"""Bus cycles per second of the running bear_manager node against the BEAR emulator (issue 8).

Starts one BEAR emulator process per chain and one bear_manager process per chain, unpaced
(``max_cycle_rate_hz: 0``, the shipped rates otherwise: joint_states at 1 kHz, the status poll
at 100 Hz), enables the chains, streams an impedance command at 500 Hz from this process, and
reads the managers' own ``cycle_rate_hz`` from ``diagnostics`` (bus cycles per second over each
diagnostics period) for ``--seconds``. Prints a markdown table and one JSON line.

Compare with ``bench_bus.py`` (a): the driver alone against the same emulator; the difference
is the node's own work per cycle (make_safe, the register conversion, publishing, the poll).
On this machine the Python emulator's pty round trip, not the node, bounds the rate.

    scripts/nabi dev python src/nabi_hw/benchmarks/bench_node.py [--chains 1|2] [--seconds 10]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1] / "test"))

from hw_graph import (Processes, RosProbe, domain_id, graph_namespace, wait_for,  # noqa: E402
                      write_config)

LEGS = ("front", "back")
IDS = {"front": ("1", "2", "3"), "back": ("4", "5", "6")}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--chains", type=int, choices=(1, 2), default=1)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    legs = LEGS[:args.chains]
    from diagnostic_msgs.msg import DiagnosticArray  # noqa: F401
    from nabi_msgs.msg import JointCommand
    from std_srvs.srv import SetBool

    with tempfile.TemporaryDirectory(prefix="nabi_bench_node_") as d:
        tmp = Path(d)
        domain = domain_id(7)
        ns = graph_namespace(7)
        procs = Processes(tmp, domain)
        ports = {leg: str(tmp / f"{leg}_port") for leg in LEGS}
        # the robot's 2 ms reply and 20 ms silence bounds are for the real bus; a Python
        # emulator sharing two cores with the node misses them now and then
        config = write_config(tmp, ports, max_cycle_rate_hz=0.0, diagnostics_rate_hz=2.0,
                              command_timeout_s=0.2, reply_timeout_s=0.005,
                              measurement_timeout_s=0.25)
        probe = None
        stop = threading.Event()
        try:
            for leg in legs:
                procs.start_emulator(f"emu_{leg}", "nabi_hw.emulators.bear", ports[leg],
                                     "--ids", *IDS[leg])
                procs.start(f"bear_{leg}", "-m", "nabi_hw.nodes.bear_manager", "--ros-args",
                            "-r", f"__ns:={ns}", "-r", f"__node:=bear_{leg}", "-p", f"chain:={leg}",
                            "-p", f"config_file:={config}")
            probe = RosProbe(domain, "bench_probe", namespace=ns)
            probe.subscribe_diagnostics()
            pub = probe.node.create_publisher(JointCommand, "joint_commands", 10)
            msg = JointCommand(name=[f"{leg}_{j}" for leg in legs
                                     for j in ("hip_yaw", "hip_pitch", "knee")])
            n = len(msg.name)
            msg.mode = [3] * n
            msg.position_rad, msg.velocity_rad_s = [0.1] * n, [0.0] * n
            msg.effort_nm, msg.kp_nm_per_rad, msg.kd_nm_s_per_rad = [0.0] * n, [5.0] * n, [0.2] * n

            def command_loop():
                while not stop.wait(0.002):
                    pub.publish(msg)

            threading.Thread(target=command_loop, daemon=True).start()
            for leg in legs:
                wait_for(lambda leg=leg: probe.diagnostics(f"BEAR {leg} chain"), 90,
                         f"{leg} manager", detail=lambda: f"{probe.node.get_node_names()}\n"
                                                          f"{procs.logs()}")
                r = probe.call(SetBool, f"{leg}/enable", SetBool.Request(data=True))
                assert r.success, r.message
            time.sleep(2.0)  # settle: warm caches, first diagnostics window
            rates = {leg: [] for leg in legs}
            seen = {leg: None for leg in legs}
            enabled = {leg: [] for leg in legs}
            t_end = time.monotonic() + args.seconds
            while time.monotonic() < t_end:
                for leg in legs:
                    entry = probe.diagnostics(f"BEAR {leg} chain")
                    if entry is not None and entry[3] != seen[leg]:
                        seen[leg] = entry[3]
                        rates[leg].append(float(entry[2]["cycle_rate_hz"]))
                        enabled[leg].append(entry[2].get("enabled") == "True")
                time.sleep(0.05)
            last = {leg: probe.diagnostics(f"BEAR {leg} chain")[2] for leg in legs}
        finally:
            stop.set()
            if probe is not None:
                probe.close()
            procs.stop_all()
    result = {"chains": args.chains, "seconds": args.seconds, "python": platform.python_version(),
              "machine": platform.machine(), "cpus": os.cpu_count(),
              "per_chain": {leg: {"cycles_per_s_median": statistics.median(rates[leg]) if rates[leg] else None,
                                  "cycles_per_s_min": min(rates[leg], default=None),
                                  "latency_p50_us": last[leg].get("latency_p50_us"),
                                  "latency_p99_us": last[leg].get("latency_p99_us"),
                                  "complete_cycles": last[leg].get("complete_cycles"),
                                  "cycles": last[leg].get("cycles"),
                                  "enabled_fraction": (sum(enabled[leg]) / len(enabled[leg])
                                                       if enabled[leg] else None),
                                  "faults": last[leg].get("faults") or last[leg].get("latched_fault")}
                        for leg in legs}}
    print("| chain | node bus cycles/s (median) | min | round trip p50 / p99 |")
    print("|---|---|---|---|")
    for leg, r in result["per_chain"].items():
        med = r["cycles_per_s_median"]
        print(f"| {leg} | {med:.0f} | {r['cycles_per_s_min']:.0f} | "
              f"{r['latency_p50_us']} / {r['latency_p99_us']} us |" if med else f"| {leg} | - |")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
