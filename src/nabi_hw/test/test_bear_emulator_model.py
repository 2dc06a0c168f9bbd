"""The BEAR emulator's model alone (no pty): protocol answers, dynamics, watchdog, e-stop."""
import struct

import pytest

from nabi_hw.core import bear_protocol as bp
from nabi_hw.core.bear_registers import Mode, TorqueEnable, default_register_table
from nabi_hw.emulators.bear import BearBusModel

T = default_register_table()


def send(model, packet, now):
    (frame,) = bp.iter_frames(bp.BearStreamParser().feed(packet))
    return [bp.decode_packet(r) for r in model.handle(frame, now)]


def write(model, aid, now, bank="status", **values):
    reg = T.status if bank == "status" else T.config
    assert send(model, bp.encode_write(aid, [(reg(k), v) for k, v in values.items()]), now) == []


def read(model, aid, now, *names, bank="status"):
    regs = [(T.status if bank == "status" else T.config)(n) for n in names]
    (frame,) = send(model, bp.encode_read(aid, regs), now)
    return bp.decode_read_reply(frame, aid, regs)


def test_ping_read_write_and_unknown_id():
    m = BearBusModel([1, 2], now_s=0.0)
    (reply,) = send(m, bp.encode_ping(2), 0.0)
    assert reply.id == 2 and bp.decode_ping_reply(reply, 2).versions[0] == 0x0206
    assert send(m, bp.encode_ping(9), 0.0) == []
    write(m, 1, 0.0, bank="config", watchdog_timeout=2500, limit_i_max=7.5)
    assert read(m, 1, 0.0, "watchdog_timeout", "limit_i_max", bank="config") == (2500, 7.5)
    assert read(m, 2, 0.0, "watchdog_timeout", bank="config") == (0,)


def test_bulk_replies_in_order_skipping_missing():
    m = BearBusModel([1, 3], now_s=0.0, initial_positions_rad=[0.25, -0.5])
    bulk = bp.BulkExchange([1, 2, 3], [T.status("present_position"), T.status("goal_position")],
                           [T.status("goal_position")])
    replies = send(m, bulk.encode([1.0, 2.0, 3.0]), 0.0)
    assert [r.id for r in replies] == [1, 3]
    assert struct.unpack("<ff", replies[1].data) == (-0.5, 3.0)
    res = bulk.parse(b"".join(r.to_bytes() for r in replies))
    assert res.missing_ids == (2,) and res.values[1] == (0.25, 1.0)


def test_position_mode_converges():
    m = BearBusModel([1], now_s=0.0)
    write(m, 1, 0.0, bank="config", mode=Mode.POSITION)
    write(m, 1, 0.0, goal_position=1.0, torque_enable=1)
    for k in range(1, 41):  # the model integrates at most 0.1 s per call
        m.tick(0.05 * k)
    (q,) = read(m, 1, 2.0, "present_position")
    assert q == pytest.approx(1.0, abs=0.02)


def test_force_mode_spring_and_feed_forward():
    m = BearBusModel([1], now_s=0.0)
    write(m, 1, 0.0, bank="config", mode=Mode.FORCE, p_gain_force=5.0, d_gain_force=0.5)
    write(m, 1, 0.0, goal_position=0.5, goal_iq=0.0, torque_enable=1)
    for k in range(1, 40):
        m.tick(0.05 * k)
    (q,) = read(m, 1, 2.0, "present_position")
    assert q == pytest.approx(0.5, abs=0.02)
    # feed-forward shifts the equilibrium by goal_iq / P (viscous friction aside)
    write(m, 1, 2.0, goal_iq=1.0)
    for k in range(1, 60):
        m.tick(2.0 + 0.05 * k)
    (q,) = read(m, 1, 5.0, "present_position")
    assert q == pytest.approx(0.5 + 1.0 / 5.0, abs=0.02)


def test_torque_mode_accelerates_and_current_is_limited():
    m = BearBusModel([1], now_s=0.0)
    write(m, 1, 0.0, bank="config", limit_i_max=2.0)
    write(m, 1, 0.0, goal_iq=10.0, torque_enable=1)
    m.tick(0.05)
    v, iq = read(m, 1, 0.05, "present_velocity", "present_iq")
    assert v > 0 and iq == pytest.approx(2.0, abs=1e-3)


def test_watchdog_trips_in_mode_0_only():
    m = BearBusModel([1, 2], now_s=0.0)
    write(m, 1, 0.0, bank="config", watchdog_timeout=10_000)  # 10 ms, mode 0
    write(m, 2, 0.0, bank="config", watchdog_timeout=10_000, mode=Mode.FORCE)
    for aid in (1, 2):
        write(m, aid, 0.0, goal_iq=0.5, torque_enable=1)
    write(m, 1, 0.008, goal_iq=0.5)  # a command within the timeout keeps it alive
    m.tick(0.015)
    assert read(m, 1, 0.015, "torque_enable") == (TorqueEnable.ON,)
    m.tick(0.03)
    (frame,) = send(m, bp.encode_read(1, [T.status("torque_enable")]), 0.03)
    assert bp.decode_read_reply(frame, 1, [T.status("torque_enable")]) == (TorqueEnable.DAMPING,)
    assert frame.error_flags & bp.ErrorFlags.WATCHDOG
    assert read(m, 2, 0.03, "torque_enable") == (TorqueEnable.ON,)  # mode 3: no watchdog


def test_estop_latches_until_cleared():
    m = BearBusModel([1], now_s=0.0)
    write(m, 1, 0.0, goal_iq=3.0, torque_enable=1)
    m.tick(0.1)
    write(m, 1, 0.1, torque_enable=3)
    write(m, 1, 0.1, torque_enable=1)  # refused while latched
    m.tick(1.0)
    (frame,) = send(m, bp.encode_read(1, [T.status("torque_enable"),
                                          T.status("present_velocity")]), 1.0)
    te, v = bp.decode_read_reply(frame, 1, [T.status("torque_enable"),
                                            T.status("present_velocity")])
    assert te == TorqueEnable.DAMPING and abs(v) < 0.05 and frame.error_flags & 0x08
    write(m, 1, 1.0, torque_enable=0)
    (frame,) = send(m, bp.encode_ping(1), 1.0)
    assert not frame.error_flags & bp.ErrorFlags.WATCHDOG


def test_save_config_refused_while_enabled_and_comm_warning_once():
    m = BearBusModel([1], now_s=0.0)
    write(m, 1, 0.0, torque_enable=1)
    send(m, bp.encode_save_config(1), 0.0)
    assert m.actuators[1].saves == 0
    write(m, 1, 0.0, torque_enable=0)
    send(m, bp.encode_save_config(1), 0.0)
    assert m.actuators[1].saves == 1
    m.corrupt_packet()
    assert send(m, bp.encode_ping(1), 0.0)[0].error_flags & bp.ErrorFlags.COMMUNICATION
    assert not send(m, bp.encode_ping(1), 0.0)[0].error_flags & bp.ErrorFlags.COMMUNICATION
