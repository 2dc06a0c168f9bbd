"""nabi_model.realtime: the NABI_RT grammar, applying it (in a child process, so this test's own
scheduling is left alone), the deadline accounting and the idle-time garbage collector."""
import gc
import json
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from nabi_model.errors import ConfigError
from nabi_model import realtime
from nabi_model.realtime import IdleCollector, LogHistogram, LoopStats, RealtimeRequest, ThreadDemoter


@pytest.mark.parametrize("text, expected", [
    ("", RealtimeRequest()),
    ("other", RealtimeRequest()),
    ("fifo:80 cpus=1 mlock", RealtimeRequest("fifo", 80, (1,), True)),
    ("rr:20 cpus=1,0", RealtimeRequest("rr", 20, (0, 1))),
    ("fifo", RealtimeRequest("fifo", 50)),
    ("other nice=-10", RealtimeRequest(nice=-10)),
    ("fifo:10 python=other", RealtimeRequest("fifo", 10, python_other=True)),
    ("fifo:80 cpus=1 cpu_latency_us=0", RealtimeRequest("fifo", 80, (1,), cpu_latency_us=0)),
])
def test_the_grammar_reads_what_the_start_scripts_write(text, expected):
    request = RealtimeRequest.parse(text)
    assert request == expected
    assert RealtimeRequest.parse(request.text()) == request


@pytest.mark.parametrize("text, words", [
    ("fast:80", "is not fifo:N"), ("fifo:x", "not an integer"), ("fifo:0", "not in 1..99"),
    ("fifo:100", "not in 1..99"), ("other:5", "takes no priority"), ("cpus=", "no CPU"),
    ("cpus=a", "integers"), ("nice=-30", "not in -20..19"), ("cpus=-1", "negative"),
    ("cpu_latency_us=x", "cpu_latency_us=N with an integer"), ("cpu_latency_us=-1", "not in 0..2000000000"),
])
def test_a_wrong_word_is_a_config_error_naming_the_variable(text, words):
    with pytest.raises(ConfigError) as err:
        RealtimeRequest.parse(text)
    assert err.value.key == "NABI_RT" and words in str(err.value)


def _apply_in_child(text: str) -> dict:
    code = ("import json, os; from nabi_model import realtime as r\n"
            f"rep = r.apply(r.RealtimeRequest.parse({text!r}))\n"
            "print(json.dumps({'line': rep.line(), 'refused': rep.refused, 'policy': rep.policy,"
            " 'priority': rep.priority, 'cpus': rep.cpus, 'sched': os.sched_getscheduler(0),"
            " 'nice': os.getpriority(os.PRIO_PROCESS, 0)}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    return json.loads(out.stdout)


@pytest.mark.skipif(os.geteuid() != 0, reason="real-time priority needs root or CAP_SYS_NICE here")
def test_apply_grants_fifo_and_a_cpu_and_says_so():
    got = _apply_in_child("fifo:5 cpus=0")
    assert got["refused"] == [] and got["sched"] == os.SCHED_FIFO and got["priority"] == 5
    assert got["cpus"] == [0] and got["line"] == "real time: SCHED_FIFO 5, cpus 0"


def test_a_refused_request_is_reported_and_the_process_runs_on():
    got = _apply_in_child("other cpus=4095")  # no such CPU: refused, not raised
    assert got["refused"] and "cpus (4095,)" in got["refused"][0]
    assert "REFUSED" in got["line"] and "running on without it" in got["line"]
    assert got["sched"] == os.SCHED_OTHER


@pytest.mark.skipif(not os.access(realtime.CPU_LATENCY_DEVICE, os.W_OK),
                    reason="the PM QoS CPU-latency device needs root here")
def test_the_cpu_latency_request_is_held_while_the_process_lives():
    code = ("import json; from nabi_model import realtime as r\n"
            "rep = r.apply(r.RealtimeRequest.parse('other cpu_latency_us=7'))\n"
            "print(json.dumps({'line': rep.line(), 'refused': rep.refused,"
            " 'machine_us': rep.cpu_latency.machine_latency_us()}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    got = json.loads(out.stdout)
    assert got["refused"] == [] and "CPU wake-up latency held at 7 us" in got["line"]
    assert got["machine_us"] <= 7  # the smallest request of all holders; another may ask for less
    hold = realtime.CpuLatencyHold(2_000_000_000)  # the kernel's default: changes nothing
    assert hold.held and hold.machine_latency_us() <= 2_000_000_000
    hold.close()
    assert not hold.held
    hold.close()  # twice is harmless


def test_a_cpu_latency_request_the_machine_cannot_hold_is_refused_and_said(tmp_path, monkeypatch):
    missing = tmp_path / "no_cpu_dma_latency"
    with pytest.raises(FileNotFoundError):
        realtime.CpuLatencyHold(0, device=str(missing))
    monkeypatch.setattr(realtime, "CPU_LATENCY_DEVICE", str(missing))
    report = realtime.apply(RealtimeRequest.parse("other cpu_latency_us=0"))
    assert report.cpu_latency is None
    assert report.refused == [f"cpu_latency_us 0: {missing}: No such file or directory"]
    assert "REFUSED: cpu_latency_us 0" in report.line() and "running on without it" in report.line()


def test_deep_cpu_idle_drops_the_cpu_latency_request_and_nothing_else():
    assert realtime.with_cpu_idle("fifo:80 cpus=1 cpu_latency_us=0", "deep") == "fifo:80 cpus=1"
    assert realtime.with_cpu_idle("fifo:80 cpus=1 cpu_latency_us=0", "poll") == "fifo:80 cpus=1 cpu_latency_us=0"
    assert realtime.with_cpu_idle("", "deep") == ""
    with pytest.raises(ConfigError):
        realtime.with_cpu_idle("fifo:80", "never")


def test_nice_is_applied_to_the_thread_that_asks():
    assert _apply_in_child("other nice=5")["nice"] == 5


@pytest.mark.skipif(os.geteuid() != 0, reason="real-time priority needs root or CAP_SYS_NICE here")
def test_demote_threads_puts_the_named_threads_back_to_normal_scheduling():
    """A thread that inherited the process's SCHED_FIFO (the middleware's background writer)
    goes back to SCHED_OTHER; the others keep their class."""
    code = ("import ctypes, json, os, threading\n"
            "from nabi_model import realtime as r\n"
            "r.apply(r.RealtimeRequest.parse('fifo:5'))\n"
            "ready, done, tids = threading.Event(), threading.Event(), {}\n"
            "def worker(name):\n"
            "    ctypes.CDLL(None).prctl(15, name.encode(), 0, 0, 0)  # PR_SET_NAME\n"
            "    tids[name] = threading.get_native_id()\n"
            "    if len(tids) == 2: ready.set()\n"
            "    done.wait()\n"
            "ts = [threading.Thread(target=worker, args=(n,)) for n in ('dds.asyn.0.0', 'dds.shm.7')]\n"
            "[t.start() for t in ts]; ready.wait(10)\n"
            "names = r.demote_threads(('dds.asyn',))\n"
            "print(json.dumps({'names': names, 'asyn': os.sched_getscheduler(tids['dds.asyn.0.0']),"
            " 'shm': os.sched_getscheduler(tids['dds.shm.7']), 'main': os.sched_getscheduler(0)}))\n"
            "done.set(); [t.join() for t in ts]")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    got = json.loads(out.stdout)
    assert got["names"] == ["dds.asyn.0.0"]
    assert got["asyn"] == os.SCHED_OTHER
    assert got["shm"] == os.SCHED_FIFO and got["main"] == os.SCHED_FIFO


def test_thread_demoter_reads_a_name_until_two_looks_agree_then_never_again(monkeypatch):
    """A thread that names itself after the first look is still found; once every name has been
    read the same twice, a look opens no file (it ran once a second in the 1 kHz loops)."""
    opened = []
    real_open = open

    def counting_open(path, *args, **kwargs):
        opened.append(path)
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(realtime, "open", counting_open, raising=False)
    started, rename, renamed, done = (threading.Event() for _ in range(4))

    tids = []

    def worker():
        tids.append(str(threading.get_native_id()))
        started.set()
        rename.wait(10)
        import ctypes
        ctypes.CDLL(None).prctl(15, b"nabi.test.late", 0, 0, 0)  # PR_SET_NAME
        renamed.set()
        done.wait(10)

    demoter = ThreadDemoter(("nabi.test",))
    thread = threading.Thread(target=worker)
    thread.start()
    try:
        started.wait(10)
        assert demoter() == []  # still named as its parent
        rename.set()
        assert renamed.wait(10)
        assert demoter() == ["nabi.test.late"]  # SCHED_OTHER already: named, nothing to change
        demoter()  # the second look that agrees
        opened.clear()
        assert demoter() == ["nabi.test.late"] and opened == []
    finally:
        done.set()
        thread.join()
    deadline = time.monotonic() + 10  # the kernel drops a joined thread's task entry soon after
    while tids[0] in os.listdir("/proc/self/task") and time.monotonic() < deadline:
        time.sleep(0.001)
    assert demoter() == [] and opened == []  # the thread is gone; nothing read for it


def test_loop_stats_counts_overruns_and_the_longest_gap():
    stats = LoopStats(0.001)
    t = 0.0
    for gap in [0.001] * 10 + [0.0016, 0.001, 0.004, 0.0014]:
        t += gap
        stats.tick(t)
    assert stats.ticks == 14 and stats.overruns == 2  # 1.6 ms and 4 ms; 1.4 ms is no overrun
    assert stats.longest_gap_s == pytest.approx(0.004)
    v = stats.values()
    assert v["loop_overruns"] == "2" and v["loop_longest_gap_ms"] == "4.000"
    assert v["loop_overrun_pct"] == f"{100 * 2 / 13:.3f}"
    assert float(v["loop_ticks_per_wall_s"]) == pytest.approx(13 / (t - 0.001), rel=1e-3)


def test_histogram_percentiles_agree_with_numpy_within_a_bin():
    rng = np.random.default_rng(3)
    samples = rng.lognormal(math.log(4e-4), 0.6, 20000)
    hist = LogHistogram()
    for x in samples:
        hist.add(float(x))
    for q in (50, 99):
        assert hist.percentile_s(q) == pytest.approx(np.percentile(samples, q), rel=0.03)
    assert hist.max_s == samples.max() and hist.count == len(samples)
    hist.add(math.nan)  # ignored, like a negative latency
    hist.add(-1.0)
    assert hist.count == len(samples)
    assert math.isnan(LogHistogram().percentile_s(50))


@pytest.fixture
def started_collector():
    """start(IdleCollector) with a clock the test moves (no dependence on how busy the machine
    is); the garbage collector is given back as it was."""
    was_enabled = gc.isenabled()
    now = [100.0]
    started = []

    def start(**kwargs):
        collector = IdleCollector(clock=lambda: now[0], **kwargs)
        collector.start()
        started.append(collector)
        return collector, now

    yield start
    for collector in started:
        collector.stop()
    gc.unfreeze()
    if not was_enabled:
        gc.disable()
    assert gc.isenabled() == was_enabled


def test_idle_collector_freezes_start_up_and_collects_only_with_slack_or_when_overdue(started_collector):
    collector, now = started_collector(young_every_s=0.01, full_every_s=1000.0, min_slack_s=0.001)
    assert not gc.isenabled() and gc.get_freeze_count() > 0
    assert not collector.maybe_collect(0.002)   # not due yet
    now[0] += 0.02
    assert not collector.maybe_collect(0.0005)  # due, but too little slack
    assert collector.maybe_collect(0.002)       # due and enough slack
    assert not collector.maybe_collect(0.002)   # not due again yet
    now[0] += 0.12                              # over ten periods late: collects anyway
    assert collector.maybe_collect(0.0)
    assert collector.collections == 2 and collector.full_collections == 0


def test_idle_collector_collects_in_full_only_with_its_own_slack_or_a_period_late(started_collector):
    collector, now = started_collector(young_every_s=0.01, full_every_s=1.0, min_slack_s=0.0002,
                                       full_min_slack_s=0.001)
    now[0] += 1.5                               # a full collection is due
    assert collector.maybe_collect(0.0005)      # slack for a young one only
    assert (collector.collections, collector.full_collections) == (1, 0)
    now[0] += 0.02
    assert collector.maybe_collect(0.002)       # the full one's slack
    assert collector.full_collections == 1
    now[0] += 2.1                               # due again and a whole period late:
    assert collector.maybe_collect(0.0005)      # full even with a young one's slack
    assert collector.full_collections == 2


def test_a_realtime_process_gets_the_fastdds_thread_profile_unless_it_has_its_own(tmp_path):
    import nabi_ros
    env = {}
    path = nabi_ros.use_fastdds_thread_profile(env)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == path
    text = open(path).read()
    assert "<builtin_controllers_sender_thread>" in text and "<scheduling_policy>0<" in text
    own = {"FASTDDS_DEFAULT_PROFILES_FILE": str(tmp_path / "mine.xml")}
    assert nabi_ros.use_fastdds_thread_profile(own) == ""
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in own


@pytest.mark.skipif(os.geteuid() != 0, reason="real-time priority needs root or CAP_SYS_NICE here")
def test_the_middleware_sender_thread_starts_at_normal_scheduling_in_a_realtime_process():
    """Under the profile, Fast DDS starts its sender thread at SCHED_OTHER although the process
    (and every other middleware thread) is SCHED_FIFO: checked in a real rclpy process."""
    from nabi_testing import require
    require("rclpy")
    from nabi_testing.graph_processes import claim_domain, isolated_env
    code = ("import json, os\n"
            "import nabi_ros\n"
            "nabi_ros.apply_realtime_from_environment('probe')\n"
            "import rclpy\n"
            "rclpy.init()\n"
            "node = rclpy.create_node('probe')\n"
            "threads = {}\n"
            "for tid in os.listdir('/proc/self/task'):\n"
            "    name = open(f'/proc/self/task/{tid}/comm').read().strip()\n"
            "    if name.startswith('dds.'):\n"
            "        threads[name] = os.sched_getscheduler(int(tid))\n"
            "print(json.dumps(threads))\n"
            "node.destroy_node(); rclpy.shutdown()")
    env = dict(isolated_env(claim_domain("fastdds_thread_profile")), NABI_RT="fifo:5")
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        env.pop(name, None)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=60, check=True)
    threads = json.loads(out.stdout.strip().splitlines()[-1])
    sender = [n for n in threads if n.startswith("dds.asyn")]
    assert sender and all(threads[n] == os.SCHED_OTHER for n in sender), threads
    assert any(n.startswith("dds.shm") and threads[n] == os.SCHED_FIFO for n in threads), threads


def test_loop_stats_says_when_the_longest_gap_ended():
    stats = LoopStats(0.001)
    assert stats.values()["loop_longest_gap_end_s"] == ""
    for t in (10.000, 10.001, 10.050, 10.051, 10.060):
        stats.tick(t)
    assert stats.longest_gap_end_s == pytest.approx(10.050)
    assert stats.values()["loop_longest_gap_end_s"] == "10.050000"


def _proc_stat(steal_ticks):
    """A /proc/stat with these steal counters (clock ticks) per CPU."""
    lines = ["cpu  1 2 3 4 5 6 7 %d 0 0" % sum(steal_ticks)]
    lines += [f"cpu{i} 1 2 3 4 5 6 7 {s} 0 0" for i, s in enumerate(steal_ticks)]
    return "\n".join(lines + ["intr 0", "ctxt 0"]) + "\n"


def test_steal_watch_finds_the_hypervisors_stalls_per_cpu(tmp_path):
    from nabi_model.realtime import StealWatch
    tick = 1.0 / os.sysconf("SC_CLK_TCK")
    path = tmp_path / "stat"
    now = [0.0]
    watch = StealWatch(path=str(path), clock=lambda: now[0])
    # cpu1: 0 ticks, then 10 ticks over two readings (one stall), then one lone tick; cpu0 quiet
    for t, ticks in [(0.00, (0, 0)), (0.02, (0, 0)), (0.04, (0, 4)), (0.06, (0, 10)), (0.08, (0, 10)),
                     (0.10, (0, 11)), (0.12, (0, 11))]:
        now[0] = t
        path.write_text(_proc_stat(ticks))
        watch.sample()
    assert watch.cpus() == 2
    assert watch.total_s() == pytest.approx((0.0, 11 * tick))
    stalls = watch.stalls(min_s=5 * tick)
    assert len(stalls) == 1
    cpu, start, end, stolen = stalls[0]
    assert (cpu, start, end) == (1, 0.02, 0.06) and stolen == pytest.approx(10 * tick)
    assert watch.stolen_s(0.03, 0.05) == pytest.approx((0.0, 10 * tick))  # the readings around it
    assert watch.stolen_s(0.085, 0.095) == pytest.approx((0.0, 1 * tick))
    assert watch.stolen_s(0.11, 0.12) == pytest.approx((0.0, 0.0))


def test_steal_watch_reads_this_machines_counters():
    from nabi_model.realtime import StealWatch
    watch = StealWatch(period_s=0.005).start()
    deadline = time.monotonic() + 10
    while len(watch.samples) < 3 and time.monotonic() < deadline:
        time.sleep(0.005)
    watch.stop()
    assert watch.cpus() >= 1 and len(watch.samples) >= 4
    assert all(s >= 0 for s in watch.total_s())
