"""sched_trace's reading of `perf sched timehist`: runs, delays, and who ran while a thread
waited, on a hand-written trace (the tool itself needs perf and root; this needs neither)."""

import sched_trace

# time, cpu, task, wait, sch delay, run (ms): the loop sleeps, is woken at 10.0010 but its
# middleware thread (same core, same priority) runs 0.6 ms first; later a short, clean wake
TIMEHIST = """\
           time    cpu  task name                       wait time  sch delay   run time
                        [tid/pid]                          (msec)     (msec)     (msec)
--------------- ------  ------------------------------  ---------  ---------  ---------
   10.000500 [0001]  loop[100]                            0.000      0.000      0.500
   10.001600 [0001]  dds.shm[101/100]                     0.900      0.010      0.600
   10.001900 [0001]  loop[100]                            0.600      0.600      0.300
   10.002950 [0000]  other[200]                           0.000      0.000      2.900
   10.003000 [0001]  loop[100]                            1.000      0.020      0.080
not a line of the trace
"""


def test_runs_are_read_from_the_switch_out_lines():
    runs = sched_trace.parse_timehist(TIMEHIST)
    assert [r.thread for r in runs] == ["loop[100]", "dds.shm[101/100]", "loop[100]", "other[200]",
                                        "loop[100]"]
    assert abs(runs[2].start_s - 10.0016) < 1e-9 and abs(runs[2].delay_s - 0.0006) < 1e-9


def test_a_delayed_wake_is_laid_on_the_thread_that_ran_meanwhile_on_its_cpu():
    rows = {r["thread"]: r for r in sched_trace.thread_table(sched_trace.parse_timehist(TIMEHIST),
                                                             0.3e-3, 10)}
    loop = rows["loop[100]"]
    assert loop["runs"] == 3 and loop["delayed_wakes"] == 1
    assert loop["behind"] == {"dds.shm[101/100]": 1}   # not other[200]: another CPU
    assert loop["delay_max_ms"] == 0.6 and loop["long_runs"] == 1
    assert rows["other[200]"]["long_runs"] == 1 and rows["other[200]"]["delayed_wakes"] == 0
