"""Analysis on a small generated bag whose metrics are known in closed form (no ROS needed).

The synthetic run (written with mcap_ros2's writer, an encoder independent of ours): the base
moves forward at 0.35 m/s while the command in use is 0.4 m/s; it makes three ballistic jumps of
0.35 s flight (apex rise g T^2 / 8 = 0.150 m), then drops to 0.1 m (one fall). The joints carry
a constant mechanical power tau . theta_dot = 1.5 W, so eq 6.1 gives 1.5 / (M g 0.35).
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.writer import Writer

from nabi_bringup import plot_cli, report_cli
from nabi_bringup.analysis import metrics, plots
from nabi_bringup.analysis.bag import Bag
from nabi_bringup.analysis.report import ReportOptions, build_report, format_text
from nabi_bringup.core.msgdefs import MessageDefinitions
from nabi_model.names import JOINT_NAMES, LEG_NAMES
from nabi_model.realtime import LoopStats

G = metrics.G_M_S2
RATE_HZ = 500.0
DURATION_S = 4.0
FLIGHTS = [(0.5, 0.85), (1.5, 1.85), (2.5, 2.85)]
FALL_T = 3.6
WALL0_NS = 1_700_000_000 * 10**9
SPEED, COMMAND = 0.35, 0.4


def stamp(t):
    sec = int(math.floor(t))
    return {"sec": sec, "nanosec": int(round((t - sec) * 1e9))}


def header(t, frame=""):
    return {"stamp": stamp(t), "frame_id": frame}


def base_height(t):
    for t0, t1 in FLIGHTS:
        if t0 <= t <= t1:
            v0 = G * (t1 - t0) / 2
            return 0.5 + v0 * (t - t0) - 0.5 * G * (t - t0) ** 2
    return 0.1 if t >= FALL_T else 0.5


def airborne(t):
    return any(t0 < t < t1 for t0, t1 in FLIGHTS)


def phase_and_event(t):
    for t0, t1 in FLIGHTS:
        if t0 <= t < t1:
            return "flight", "liftoff", t0
        if t1 <= t < t1 + 0.1:
            return "stance", "touchdown", t1
        if t1 + 0.1 <= t < t1 + 0.5:
            return "thrust", "nadir", t1 + 0.1
    return "stance", "", 0.0


def write_run(path: Path, gait=True, truth=True):
    defs = MessageDefinitions()
    with open(path, "wb") as stream:
        writer = Writer(stream)
        schemas = {}

        def put(topic, type_name, msg, t):
            if type_name not in schemas:
                schemas[type_name] = writer.register_msgdef(type_name, defs.schema_text(type_name))
            log = WALL0_NS + int(t * 1e9) + 300_000  # received 0.3 ms after the stamp
            writer.write_message(topic, schemas[type_name], msg, log_time=log, publish_time=log)

        n = len(JOINT_NAMES)
        for k in range(1, int(DURATION_S * RATE_HZ) + 1):
            t = k / RATE_HZ
            z = base_height(t)
            put("/joint_states", "sensor_msgs/msg/JointState",
                {"header": header(t), "name": list(JOINT_NAMES), "position": [0.1 * k / RATE_HZ] * n,
                 "velocity": [1.0] * n, "effort": [2.0, -0.5] + [0.0] * (n - 2)}, t)
            if truth:
                vz = (base_height(t + 1e-4) - base_height(t - 1e-4)) / 2e-4
                put("/sim/ground_truth", "nav_msgs/msg/Odometry",
                    {"header": header(t, "world"), "child_frame_id": "base_link",
                     "pose": {"pose": {"position": {"x": SPEED * t, "y": 0.0, "z": z},
                                       "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                              "covariance": [0.0] * 36},
                     "twist": {"twist": {"linear": {"x": SPEED, "y": 0.0, "z": vz},
                                         "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                               "covariance": [0.0] * 36}}, t)
                put("/sim/contacts", "nabi_msgs/msg/FootContact",
                    {"header": header(t, "world"), "name": list(LEG_NAMES), "in_contact": [not airborne(t)] * 2,
                     "probability": [0.0 if airborne(t) else 1.0] * 2, "normal_force_n": [0.0] * 2,
                     "source": "ground_truth"}, t)
            if gait:
                phase, event, event_t = phase_and_event(t)
                put("/gait/state", "nabi_msgs/msg/GaitState",
                    {"header": header(t), "gait": "jump", "phase": phase, "last_event": event,
                     "last_event_stamp": stamp(event_t), "event_count": 0,
                     "cmd_vel": {"linear": {"x": COMMAND, "y": 0.0, "z": 0.0},
                                 "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                     "fault": False, "fault_reason": ""}, t)
            if k % 5 == 0:
                put("/actuator_status", "nabi_msgs/msg/ActuatorStatus",
                    {"header": header(t), "name": list(JOINT_NAMES), "torque_enable": [1] * n, "mode": [3] * n,
                     "current_a": [math.sin(t)] * n, "torque_nm": [0.0] * n, "bus_voltage_v": [30.0] * n,
                     "winding_temperature_c": [30.0] * n, "powerstage_temperature_c": [30.0] * n,
                     "ic_temperature_c": [30.0] * n, "error_bits": [0] * n, "warning_bits": [0] * n}, t)
            if k % int(RATE_HZ) == 0:  # once a second: a loop's deadline figures so far
                values = loop_figures(t).values()
                values.update(unanswered_steps=str(k // 100), realtime="real time: SCHED_FIFO 80, cpus 1")
                put("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
                    {"header": header(t), "status": [
                        {"level": 0, "name": "sim: simulation", "message": "running", "hardware_id": "mujoco",
                         "values": [{"key": key, "value": value} for key, value in values.items()]},
                        {"level": 0, "name": "other: no loop", "message": "", "hardware_id": "",
                         "values": [{"key": "x", "value": "1"}]}]}, t)
            if k % 50 == 0:
                put("/cmd_vel", "geometry_msgs/msg/Twist",
                    {"linear": {"x": COMMAND, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}, t)
        writer.finish()
    return path


def loop_figures(until_s: float) -> LoopStats:
    """A 1 kHz loop that ran until until_s, one tick a second 2 ms late (a 3 ms gap), and
    latencies of 0.4 ms (0.9 ms every hundredth)."""
    stats = LoopStats(0.001)
    for k in range(int(round(until_s * 1000))):
        stats.tick(k * 0.001 + 0.002 * ((k + 500) // 1000))
        stats.latency(0.0009 if k % 100 == 0 else 0.0004)
    return stats


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory):
    return write_run(tmp_path_factory.mktemp("analysis") / "run.mcap")


@pytest.fixture(scope="module")
def report(run_bag):
    return build_report(Bag.open(run_bag), ReportOptions(mass_kg=11.0))


def test_deadline_figures_are_the_last_a_loop_reported(report):
    d = report["deadlines"]
    assert list(d) == ["sim: simulation"], "statuses without loop_* figures are left out"
    sim, expected = d["sim: simulation"], loop_figures(DURATION_S)
    assert sim["loop_ticks"] == expected.ticks == 4000
    assert sim["loop_overruns"] == expected.overruns == 4
    assert sim["loop_longest_gap_ms"] == pytest.approx(3.0)
    assert sim["loop_latency_ms_p50"] == pytest.approx(0.4, rel=0.02)
    assert sim["loop_latency_ms_p99"] == pytest.approx(0.4, rel=0.02)
    assert sim["loop_latency_ms_max"] == pytest.approx(0.9)
    assert sim["unanswered_steps"] == 4 * RATE_HZ // 100
    text = format_text(report)
    assert "sim: simulation: period 1.000 ms, 4000 ticks" in text and "overruns 4 (0.100 %)" in text
    assert "real time: SCHED_FIFO 80, cpus 1" in text


def test_jump_apexes_are_found_with_their_height(report):
    jumps = report["jumps"]
    assert jumps["count"] == 3 and "sim/contacts" in jumps["method"]
    rise = G * 0.35 ** 2 / 8
    for apex, (t0, t1) in zip(jumps["apexes"], FLIGHTS):
        assert apex["rise_m"] == pytest.approx(rise, abs=2e-3)
        assert apex["t_s"] == pytest.approx(0.5 * (t0 + t1), abs=2.5e-3)


def test_a_flight_the_record_cuts_is_not_a_hop():
    """A record that stops (or starts) while the robot is in the air has seen only part of that
    flight: its highest sample is not the apex, and was read as a low hop (a 60 s pronking run
    on the wall clock reported a 0.13 m hop among 0.19-0.20 m ones). Only whole flights count."""
    t = np.arange(0.0, 1.0, 0.001)
    contact = np.ones((len(t), 2), dtype=bool)
    airborne = ((t >= 0.2) & (t < 0.5)) | (t >= 0.8) | (t < 0.05)
    contact[airborne] = False
    flights = metrics.flight_intervals(t, contact)
    assert flights == [pytest.approx((0.2, 0.5))]
    z = 0.6 + np.where((t >= 0.2) & (t < 0.5), (t - 0.2) * (0.5 - t) * 4.9, 0.0)
    z[t >= 0.8] = 0.6 + (t[t >= 0.8] - 0.8) * 1.0  # rising when the record ends
    p = np.column_stack([np.zeros_like(t), np.zeros_like(t), z])
    apexes = metrics.jump_apexes(t, p, flights)
    assert len(apexes) == 1 and apexes[0].t_s == pytest.approx(0.35, abs=1e-3)
    # a height record that ends inside a flight the contacts saw whole leaves that flight out
    assert metrics.jump_apexes(t[t < 0.4], p[t < 0.4], flights) == []


def test_velocity_tracking_error_is_speed_minus_command(report):
    tracking = report["tracking"]
    assert tracking["command_source"].startswith("gait/state")
    assert tracking["linear_x_m_s"]["mean"] == pytest.approx(SPEED - COMMAND, abs=1e-9)
    assert tracking["linear_x_m_s"]["rms"] == pytest.approx(COMMAND - SPEED, abs=1e-9)
    assert tracking["angular_z_rad_s"]["rms"] == pytest.approx(0.0, abs=1e-12)


def test_the_fall_is_counted_once(report):
    falls = report["falls"]
    assert falls["count"] == 1 and falls["fallen_at_end"]
    assert falls["events"][0]["t_s"] == pytest.approx(FALL_T, abs=1.0 / RATE_HZ)


def test_cost_of_transport_follows_eq_6_1(report):
    cot = report["cost_of_transport"]
    expected = 1.5 / (11.0 * G * SPEED)
    span = DURATION_S - 1.0 / RATE_HZ
    assert cot["energy_j"] == pytest.approx(1.5 * span, rel=1e-9)
    assert cot["distance_m"] == pytest.approx(SPEED * span, rel=1e-9)
    assert cot["cot"] == pytest.approx(expected, rel=1e-9)
    assert len(cot["steps"]) == 2 and cot["mean_step_cot"] == pytest.approx(expected, rel=1e-2)


def test_cost_of_transport_takes_the_absolute_of_the_total_power_not_per_joint():
    """|tau . theta_dot|: opposite powers of two joints cancel before the absolute value."""
    t = np.linspace(0.0, 1.0, 101)
    velocity = np.ones((101, 2))
    effort = np.tile([1.0, -1.0], (101, 1))
    assert metrics.absolute_mechanical_energy_j(t, velocity, effort)[-1] == pytest.approx(0.0)
    effort = np.tile([1.0, -3.0], (101, 1))
    assert metrics.absolute_mechanical_energy_j(t, velocity, effort)[-1] == pytest.approx(2.0)


def test_loop_rates_come_from_header_stamps_and_receive_times(report):
    rates = report["loop_rates"]
    js = rates["/joint_states"]
    assert js["count"] == DURATION_S * RATE_HZ
    assert js["stamp_rate_hz"] == pytest.approx(RATE_HZ, rel=1e-6)
    assert js["receive_rate_hz"] == pytest.approx(RATE_HZ, rel=1e-3)
    assert rates["/actuator_status"]["stamp_rate_hz"] == pytest.approx(RATE_HZ / 5, rel=1e-6)
    assert "stamp_rate_hz" not in rates["/cmd_vel"], "a Twist has no header"


def test_unstamped_commands_are_placed_on_the_stamp_clock(tmp_path):
    bag = Bag.open(write_run(tmp_path / "no_gait.mcap", gait=False))
    report = build_report(bag, ReportOptions(mass_kg=11.0))
    assert report["tracking"]["command_source"] == "cmd_vel"
    assert report["tracking"]["linear_x_m_s"]["mean"] == pytest.approx(SPEED - COMMAND, abs=1e-9)
    # the first command arrives at stamp 0.1 s (the 50th sample), mapped from its receive time
    assert report["tracking"]["span_s"] == pytest.approx(DURATION_S - 0.1, abs=2e-3)


def test_missing_data_is_said_not_failed(tmp_path):
    bag = Bag.open(write_run(tmp_path / "joints_only.mcap", gait=False, truth=False))
    report = build_report(bag)
    for section in ("jumps", "tracking", "falls", "cost_of_transport", "estimate"):
        assert "missing" in report[section]
    assert "not available" in format_text(report)
    data = bag.read(["sim/ground_truth", "odom", "joint_states", "actuator_status", "gait/state",
                     "sim/contacts", "contacts"])
    for make in plots.FIGURES.values():
        fig = make(bag, data)
        texts = [t.get_text() for ax in fig.axes for t in ax.texts] + [fig._suptitle.get_text()]
        assert any("no data" in t or "in the bag" in t for t in texts), texts
        plots.plt.close(fig)


def test_plot_cli_writes_every_figure(run_bag, tmp_path):
    assert plot_cli.main([str(run_bag), "--out", str(tmp_path / "png"), "--dpi", "40"]) == 0
    for name in plots.FIGURES:
        assert (tmp_path / "png" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_cli_prints_text_and_writes_json(run_bag, tmp_path, capsys):
    assert report_cli.main([str(run_bag), "--json", str(tmp_path / "r.json"), "--mass-kg", "11"]) == 0
    text = capsys.readouterr().out
    assert "3 apexes" in text and "1 falls" in text and "eq 6.1" in text
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["jumps"]["count"] == 3
    assert report_cli.main([str(tmp_path / "nowhere")]) == 1
    assert "no such bag" in capsys.readouterr().err


def test_gait_events_and_phases_for_fig_3_9(run_bag):
    bag = Bag.open(run_bag)
    from nabi_bringup.analysis.bag import gait_series
    gait = gait_series(bag.read(["gait/state"])["gait/state"])
    events = plots.gait_events(gait)
    assert [name for _, name in events[:3]] == ["liftoff", "touchdown", "nadir"]
    assert [plots.abbreviation(n) for _, n in events[:3]] == ["LO", "TD", "NA"]
    phases = [p for _, _, p in plots.phase_intervals(gait)]
    assert phases[:4] == ["stance", "flight", "stance", "thrust"]
    # the knee figure's title explains the marks it shows
    assert plots.legend(gait) == "LO liftoff, TD touchdown, NA nadir; ST stance, FL flight, TH thrust"


def hopping_gait(n_hops: int, period_s: float = 0.5):
    """A GaitSeries of n_hops hops at 100 Hz, each: liftoff, touchdown a third later, nadir."""
    from nabi_bringup.analysis.bag import GaitSeries
    t = np.arange(0.0, n_hops * period_s, 0.01)
    events = []
    for ti in t:
        k, frac = divmod(ti, period_s)
        name, at = ("liftoff", k * period_s) if frac < period_s / 3 else (
            ("touchdown", (k + 1 / 3) * period_s) if frac < period_s / 2 else ("nadir", (k + 0.5) * period_s))
        events.append((name, at))
    return GaitSeries(t, ["pronk"] * len(t), ["flight"] * len(t), [e for e, _ in events],
                      np.array([a for _, a in events]), np.zeros((len(t), 2)))


def test_the_event_figures_show_a_few_cycles_of_a_long_run():
    """80 hops (a 40 s run, as issue 18's unreadable Fig 3.9 had): the default window spans
    CYCLES hops from the middle, liftoff to liftoff with a little either side; a short run is
    shown whole; the window cuts every series."""
    gait = hopping_gait(80)
    t0, t1 = plots.default_window(gait)
    assert t1 - t0 == pytest.approx(plots.CYCLES * 0.5 + 2 * 0.1 * 0.5)   # a tenth of a hop either side
    lifts = [t for t, n in plots.gait_events(gait) if n == "liftoff" and t0 <= t <= t1]
    assert len(lifts) == plots.CYCLES + 1
    assert 15.0 <= t0 <= 25.0    # from the middle of the run
    assert plots.default_window(hopping_gait(plots.CYCLES)) is None
    cut = plots.within(gait, (t0, t1))
    assert cut.t_s[0] >= t0 and cut.t_s[-1] <= t1 and len(cut.gait) == len(cut.t_s) == len(cut.cmd)
    assert plots.within(gait, (100.0, 101.0)) is None


def test_plot_cli_window(run_bag, tmp_path, capsys):
    """--from/--to put every figure on that window; a window without data is refused in one line."""
    data = Bag.open(run_bag).read(["sim/ground_truth", "odom", "joint_states", "actuator_status",
                                   "gait/state", "sim/contacts", "contacts"])
    fig = plots.knee_figure(None, data, (0.5, 1.5))
    assert fig.axes[0].get_xlim() == pytest.approx((0.5, 1.5))
    assert "0.50 to 1.50 s" in fig._suptitle.get_text()
    plots.plt.close(fig)
    assert plot_cli.main([str(run_bag), "--out", str(tmp_path / "w"), "--dpi", "40", "--from", "0.5"]) == 0
    assert plot_cli.main([str(run_bag), "--out", str(tmp_path / "x"), "--from", "500", "--to", "600"]) == 1
    assert "holds no data" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        plot_cli.main([str(run_bag), "--from", "2", "--to", "1"])
