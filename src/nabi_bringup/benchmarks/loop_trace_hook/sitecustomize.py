"""loop_trace's hook: records, in the simulator's and the gait controller's processes, every loop
tick, every `spin_once`, every subscription callback, every publish longer than 0.2 ms, every
garbage collection and each diagnostics publication, with `time.perf_counter` (CLOCK_MONOTONIC,
the clock `perf sched record -k CLOCK_MONOTONIC` stamps with), and writes them at exit to
$NABI_LOOP_TRACE/<node>.<pid>.pkl as (kind, start_s, end_s, argument) tuples.

Python imports `sitecustomize` at start-up from the first directory on sys.path that has one:
loop_trace.py puts this directory first on PYTHONPATH of the graph it starts. Any other process
(the start script, the estimator, a test) and any process without NABI_LOOP_TRACE set finds
nothing to do here. A tool for finding what holds a loop up, not part of the graph: the wrappers
cost a few microseconds per call.
"""
import atexit
import os
import sys
import time

_OUT = os.environ.get("NABI_LOOP_TRACE", "")
_ARGV = " ".join(sys.argv)
_WHO = next((w for w in ("sim_node", "gait_controller") if w in _ARGV), None) if _OUT else None
PUBLISH_LONGER_THAN_S = 0.0002


def _install(who: str, out_dir: str) -> None:
    import gc
    import pickle

    import rclpy.experimental
    import rclpy.node
    import rclpy.publisher

    clock = time.perf_counter
    events = []

    def wrap_method(cls, name, kind):
        original = getattr(cls, name)

        def wrapped(*args, **kwargs):
            t0 = clock()
            try:
                return original(*args, **kwargs)
            finally:
                events.append((kind, t0, clock(), 0.0))
        setattr(cls, name, wrapped)

    factory = rclpy.experimental.EventsExecutor

    class TracedExecutor:
        def __init__(self, inner):
            self._inner = inner

        def __getattr__(self, name):
            return getattr(self._inner, name)

        def spin_once(self, timeout_sec=None):
            t0 = clock()
            try:
                return self._inner.spin_once(timeout_sec)
            finally:
                events.append(("spin", t0, clock(), -1.0 if timeout_sec is None else timeout_sec))

    rclpy.experimental.EventsExecutor = lambda *a, **k: TracedExecutor(factory(*a, **k))

    create_subscription = rclpy.node.Node.create_subscription

    def traced_subscription(self, msg_type, topic, callback, *args, **kwargs):
        def traced(msg, _callback=callback, _kind="cb:" + topic.lstrip("/")):
            t0 = clock()
            try:
                return _callback(msg)
            finally:
                events.append((_kind, t0, clock(), 0.0))
        return create_subscription(self, msg_type, topic, traced, *args, **kwargs)
    rclpy.node.Node.create_subscription = traced_subscription

    publish = rclpy.publisher.Publisher.publish

    def traced_publish(self, msg):
        t0 = clock()
        try:
            return publish(self, msg)
        finally:
            t1 = clock()
            if t1 - t0 > PUBLISH_LONGER_THAN_S:
                events.append(("pub:" + self.topic_name.lstrip("/"), t0, t1, 0.0))
    rclpy.publisher.Publisher.publish = traced_publish

    started = [0.0]

    def on_gc(phase, info):
        if phase == "start":
            started[0] = clock()
        else:
            events.append((f"gc{info['generation']}", started[0], clock(), float(info["collected"])))
    gc.callbacks.append(on_gc)

    if who == "sim_node":
        import nabi_sim.sim_node as module
        wrap_method(module.SimNode, "advance", "tick")
        wrap_method(module.SimNode, "publish_state", "publish_state")
        wrap_method(module.SimNode, "publish_diagnostics", "diagnostics")
    else:
        import nabi_control.gait_controller_node as module
        wrap_method(module.GaitControllerNode, "tick", "tick")
        wrap_method(module.GaitControllerNode, "_publish_diagnostics", "diagnostics")

    def dump():
        path = os.path.join(out_dir, f"{who}.{os.getpid()}.pkl")
        with open(path, "wb") as f:
            pickle.dump(events, f)
    atexit.register(dump)


if _WHO:
    _install(_WHO, _OUT)
