"""vcpu_witness's verdict on a late wake-up: the host's when its CPU's steal counter grew by at
least half the lateness in that window, the machine's own otherwise; and the tool end to end
where SCHED_FIFO is allowed."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from nabi_model.realtime import StealWatch

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
import vcpu_witness


def _watch(tmp_path, readings):
    """A StealWatch fed (time, steal ticks per CPU) readings from a fake /proc/stat."""
    path = tmp_path / "stat"
    now = [0.0]
    watch = StealWatch(path=str(path), clock=lambda: now[0])
    for t, ticks in readings:
        now[0] = t
        path.write_text("cpu  0 0 0 0 0 0 0 0 0 0\n"
                        + "".join(f"cpu{i} 1 1 1 1 1 1 1 {s} 0 0\n" for i, s in enumerate(ticks)))
        watch.sample()
    return watch


def test_a_late_wake_up_is_the_hosts_only_with_its_own_cpus_steal(tmp_path):
    tick_ms = 1000.0 / os.sysconf("SC_CLK_TCK")
    steps = int(round(100.0 / tick_ms))  # 100 ms of steal on CPU 1 between 1.00 and 1.12 s
    watch = _watch(tmp_path, [(0.0, (0, 0)), (1.0, (0, 0)), (1.12, (0, steps)), (2.0, (0, steps)),
                              (3.0, (0, steps))])
    late = [{"t_due": 1.01, "late_ms": 100.0}, {"t_due": 2.5, "late_ms": 30.0}]
    on_cpu1 = vcpu_witness.classify(late, watch, 1)
    assert [r["host"] for r in on_cpu1] == [True, False]
    assert on_cpu1[0]["stolen_ms"] == pytest.approx(steps * tick_ms)
    on_cpu0 = vcpu_witness.classify(late[:1], watch, 0)  # the other CPU's lateness: not stolen
    assert on_cpu0[0]["host"] is False and on_cpu0[0]["stolen_ms"] == 0.0
    per_cpu = vcpu_witness.summary(on_cpu1 + on_cpu0, 60.0, watch, {0: {"wakes": 100}, 1: {"wakes": 100}})
    assert per_cpu[1]["host"]["count"] == 1 and per_cpu[1]["guest"]["count"] == 1
    assert per_cpu[0]["guest"]["longest_ms"] == 100.0


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO 99 needs root or CAP_SYS_NICE here")
def test_the_witness_runs_a_probe_on_every_cpu(tmp_path):
    out = tmp_path / "w.json"
    done = subprocess.run([sys.executable, str(BENCHMARKS / "vcpu_witness.py"), "--seconds", "0.5",
                           "--cpu-latency-us", "0", "--json", str(out)], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    result = json.loads(out.read_text())
    cpus = sorted(os.sched_getaffinity(0))
    assert sorted(int(c) for c in result["per_cpu"]) == cpus
    # every probe woke, never more than once a millisecond (its period; on a loaded machine fewer)
    assert all(1 <= s["wakes"] <= 500 for s in result["per_cpu"].values())
    assert result["cpu_latency_us"] == 0
    assert all(0 <= s["late_p50_us"] <= s["late_p99_us"] <= s["late_p999_us"] for s in result["per_cpu"].values())
