#!/usr/bin/env python3
"""CPU and context switches of each process of the simulated graph on the wall clock.

    scripts/nabi dev python src/nabi_bringup/benchmarks/graph_cpu.py [--workspace DIR]
        [--gait pronk] [--seconds 15] [--seed 1] [--record none|bench|all] [--label TEXT]

Starts `DIR/scripts/nabi sim --headless --gait GAIT --clock realtime` (DIR: this workspace by
default; another checkout's for an old/new comparison, run in turn), waits 10 s after the
simulator starts (the stand-up and the gait's start), then reads each node's CPU time (utime +
stime, every thread) and context switches (voluntary and not, every thread) from /proc at the
start and end of a --seconds window, and the machine's idle time from /proc/stat. `--record
bench` adds the recorder with the topics bench_graph_gaits.py records (its acceptance runs),
`--record all` the recorder of every topic (`nabi sim --record`); the bag goes to a temporary
directory. The start script's own process (the supervisor) is reported as `supervisor`. Prints
one JSON line: CPU seconds per wall second and context switches per second per process, and the
idle CPUs. The machine's own speed moves these figures by about 10 % from run to run here:
compare medians of interleaved runs.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from nabi_testing.graph_processes import context_switches

TCK = os.sysconf("SC_CLK_TCK")
SETTLE_S = 10.0


def cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TCK


def idle_s() -> float:
    with open("/proc/stat") as f:
        return int(f.readline().split()[4]) / TCK


def bench_config_dir(workspace: Path, workdir: Path) -> Path:
    """The workspace's config/ with the recorder on the topics bench_graph_gaits.py records."""
    bench = (workspace / "src" / "nabi_control" / "benchmarks" / "bench_graph_gaits.py").read_text()
    recorded = json.loads(re.search(r"(?m)^RECORDED = (\[.*\])$", bench).group(1))
    out = workdir / "config"
    shutil.copytree(workspace / "src" / "nabi_bringup" / "config", out)
    rec = out / "recorder.yaml"
    text, n = re.subn(r"(?m)^(\s*topics:\s*)\[\]", r"\g<1>" + json.dumps(recorded), rec.read_text())
    if n != 1:
        raise RuntimeError(f"{rec}: no 'topics: []' line to set")
    rec.write_text(text)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workspace", default=str(Path(__file__).resolve().parents[3]))
    parser.add_argument("--gait", default="pronk")
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--record", choices=("none", "bench", "all"), default="none",
                        help="no recorder, the acceptance benchmark's topics, or every topic")
    parser.add_argument("--label", default="")
    args = parser.parse_args()
    duration = SETTLE_S + args.seconds + 5.0
    workdir = Path(tempfile.mkdtemp(prefix="graph_cpu_"))
    command = [f"{args.workspace}/scripts/nabi", "sim", "--headless", "--gait", args.gait, "--clock",
               "realtime", "--duration", f"{duration:g}", "--seed", str(args.seed)]
    if args.record != "none":
        command += ["--record", str(workdir / "bag")]
    try:
        if args.record == "bench":
            command += ["--config-dir", str(bench_config_dir(Path(args.workspace), workdir))]
        graph = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                 start_new_session=True)
    except BaseException:
        shutil.rmtree(workdir, ignore_errors=True)
        raise
    pids: dict[str, int] = {"supervisor": graph.pid}
    started = threading.Event()

    def read_output():
        for line in graph.stdout:
            m = re.search(r"started (\w+) \(pid (\d+)\)", line)
            if m:
                pids[m.group(1)] = int(m.group(2))
            if "simulating NABi-2" in line:
                started.set()
    threading.Thread(target=read_output, daemon=True).start()
    try:
        if not started.wait(120.0):
            raise RuntimeError("the simulator did not start within 120 s")
        time.sleep(SETTLE_S)
        c0 = {k: cpu_s(v) for k, v in pids.items()}
        x0 = {k: context_switches(v) for k, v in pids.items()}
        i0, w0 = idle_s(), time.monotonic()
        time.sleep(args.seconds)
        c1 = {k: cpu_s(v) for k, v in pids.items()}
        x1 = {k: context_switches(v) for k, v in pids.items()}
        i1, w1 = idle_s(), time.monotonic()
        graph.wait(timeout=duration + 60.0)
    finally:
        if graph.poll() is None:
            graph.terminate()
            graph.wait(timeout=30)
        shutil.rmtree(workdir, ignore_errors=True)
    wall = w1 - w0
    out = {"label": args.label, "workspace": args.workspace, "window_s": round(wall, 2)}
    out.update({f"{k}_cpu_per_wall_s": round((c1[k] - c0[k]) / wall, 3) for k in c0})
    out.update({f"{k}_context_switches_per_s": round((x1[k] - x0[k]) / wall) for k in x0})
    out["idle_cpus"] = round((i1 - i0) / wall, 3)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
