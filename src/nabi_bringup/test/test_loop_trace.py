"""loop_trace's reading of a traced run, on hand-built events (the tool itself runs the graph;
this does not): overruns and what their gaps held, and the simulator/delivery split of the
controller's overruns. The hook does nothing in a process without NABI_LOOP_TRACE."""
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
import loop_trace

MS = 1e-3


def steady(n, start_s=0.0, busy_s=0.3 * MS, skip=()):
    """n ticks every 1 ms (the indexes in `skip` left out: the next tick comes 2 ms later)."""
    return [("tick", start_s + k * MS, start_s + k * MS + busy_s, 0.0) for k in range(n) if k not in skip]


def test_overruns_skip_start_up_and_name_what_each_gap_held():
    events = steady(200, skip=(3, 50, 80, 120, 160))  # (the gap at 3 is start-up)
    t = lambda k: k * MS  # noqa: E731
    events += [("gc0", t(49) + 0.4 * MS, t(49) + 1.2 * MS, 0.0),          # a collection in the gap
               ("diagnostics", t(79) + 0.4 * MS, t(79) + 0.9 * MS, 0.0),  # diagnostics in it
               ("spin", t(119) + 0.35 * MS, t(119) + 1.5 * MS, 0.0002)]   # woke 0.95 ms late
    events = [("tick", e[1], e[1] + 1.6 * MS, 0.0) if e[0] == "tick" and abs(e[1] - t(100)) < 1e-12
              else e for e in events]                                     # a long tick at 100
    summary, lines = loop_trace.overrun_report(events)
    assert summary["overruns"] == 4
    assert summary["categories"] == {"garbage collection": 1, "diagnostics": 1,
                                     "woke late from spin_once": 1, "waited for its input": 1}
    long_tick = loop_trace.classify(sorted(events, key=lambda e: e[1]), loop_trace.ticks_of(events),
                                    [i for i, (s, _) in enumerate(loop_trace.ticks_of(events))
                                     if abs(s - t(100)) < 1e-12][0])
    assert long_tick == "tick longer than 1 ms"
    assert len(lines) == 4 and lines[0].startswith("gap 2.00 ms")


def test_costs_per_second_of_wall_time():
    rows = {r["kind"]: r for r in loop_trace.cost_table(steady(1001))}
    assert rows["tick"]["per_s"] == pytest.approx(1001 / 1.0003, rel=1e-3)
    assert rows["tick"]["p50_ms"] == pytest.approx(0.3) and rows["tick"]["max_ms"] == pytest.approx(0.3)


def test_the_controllers_overruns_are_split_into_the_simulators_part_and_the_deliverys():
    """Simulator steps every 1 ms and publishes 0.2 ms into each; the controller gets each
    state 0.1 ms later and ticks at once. Step 60 is 0.8 ms late (the simulator), the state of
    step 120 arrives 0.7 ms late (the delivery)."""
    sim, ctl = [], []
    for k in range(200):
        step = k * MS + (0.8 * MS if k == 60 else 0.0)
        publish = step + 0.2 * MS
        receive = publish + (0.8 * MS if k == 120 else 0.1 * MS)
        sim += [("tick", step, step + 0.3 * MS, 0.0), ("publish_state", publish, publish + 0.1 * MS, 0.0)]
        ctl += [("cb:joint_states", receive, receive + 0.02 * MS, 0.0),
                ("tick", receive + 0.03 * MS, receive + 0.4 * MS, 0.0)]
    split = loop_trace.delivery_split(sim, ctl)
    assert split["overruns_by_cause"] == {"simulator stepped late": 1, "delivered late": 1}
    assert split["delivery_ms_p50"] == pytest.approx(0.1)
    assert split["delivery_ms_max"] == pytest.approx(0.8)


def test_the_hook_does_nothing_without_its_variable(tmp_path):
    """A process whose command line names a traced node, without NABI_LOOP_TRACE: the hook
    (imported at start-up, first on PYTHONPATH) installs nothing -- it would import rclpy, which
    this interpreter's path does not have."""
    probe = tmp_path / "sim_node_probe.py"
    probe.write_text("import sitecustomize as h, sys; print(h._WHO, 'rclpy' in sys.modules)\n")
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(BENCHMARKS / "loop_trace_hook")}
    out = subprocess.run([sys.executable, str(probe)], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=60, check=True)
    assert out.stdout.split() == ["None", "False"]


def test_an_overrun_is_laid_on_the_thread_outside_the_graph_that_held_its_cpu():
    """A loop on CPU 1 (process 100) ticking every 1 ms; a kernel thread (pid 7) runs 1.1 ms on
    CPU 1 across the due time of the tick after 50, which comes 1.6 ms late; the tick after 90
    comes late with only the graph's own threads (process 100, 300) and an outsider on another
    CPU running; the tick after 130 is late outside the scheduler trace's span."""
    from sched_trace import Run
    ticks = [(k * MS + (0.6 * MS if k in (51, 91, 131) else 0.0), 0.0) for k in range(200)]
    ticks = [(t, t + 0.3 * MS) for t, _ in ticks]
    runs = [Run("[0001]", "loop[100]", 0.0, 0.12, 0.0),
            Run("[0001]", "kdamond.0[7]", 50.5 * MS, 51.6 * MS, 0.0),
            Run("[0001]", "dds.shm[101/100]", 90.5 * MS, 91.6 * MS, 0.0),
            Run("[0001]", "python[300]", 91.0 * MS, 91.5 * MS, 0.0),
            Run("[0000]", "kworker/0:1-mm_[9]", 90.5 * MS, 91.6 * MS, 0.0)]
    bad = loop_trace.overruns(ticks)
    assert [ticks[i][0] for i in bad] == pytest.approx([50 * MS, 90 * MS, 130 * MS])
    causes = loop_trace.machine_causes(ticks, bad, runs, graph_pids={100, 300}, cpus={"[0001]"})
    assert causes == {"kdamond.0": 1, "nothing outside the graph": 1, "outside the scheduler trace": 1}
    # the controller watches both loops' CPUs: the kworker on CPU 0 is then named
    both = loop_trace.machine_causes(ticks, bad, runs, graph_pids={100, 300}, cpus={"[0000]", "[0001]"})
    assert both["kworker"] == 1
    assert loop_trace.loop_cpu(runs, 100) == "[0001]"
    assert loop_trace.thread_ids("dds.shm[101/100]") == (101, 100)
    assert loop_trace.thread_ids("<idle>") == (0, 0)
