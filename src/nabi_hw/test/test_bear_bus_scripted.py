"""BearBus logic against an in-memory transport answered by the emulator model: retries,
timeouts, a missing actuator, corruption, reconnection with back-off (no pty, no waiting)."""
import math

import pytest

from nabi_hw.core import bear_protocol as bp
from nabi_hw.drivers.bear_bus import BearBus
from nabi_hw.drivers.transport import PortUnavailableError, ScriptedTransport, TransportError
from nabi_hw.emulators.bear import BearBusModel


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Responder:
    """Turns requests into the model's replies; can drop, corrupt or fail."""

    def __init__(self, ids, clock):
        self.model = BearBusModel(ids, now_s=0.0)
        self.clock = clock
        self.parser = bp.BearStreamParser()
        self.drop_ids = set()
        self.corrupt_next = 0

    def __call__(self, request):
        out = b""
        for ev in self.parser.feed(request):
            if isinstance(ev, bp.BearFrame):
                for r in self.model.handle(ev, self.clock()):
                    if r[2] in self.drop_ids:
                        continue
                    if self.corrupt_next:
                        self.corrupt_next -= 1
                        r = r[:6] + bytes([r[6] ^ 0x01]) + r[7:]
                    out += r
        return out


class Factory:
    def __init__(self, responder):
        self.responder = responder
        self.fail = 0
        self.opened = []

    def __call__(self, path, baud, timeout):
        if self.fail:
            self.fail -= 1
            raise PortUnavailableError(path, "no such device")
        t = ScriptedTransport(self.responder, path)
        self.opened.append(t)
        return t


def make(ids=(1, 2, 3), bus_ids=None, **kw):
    clock = FakeClock()
    resp = Responder(ids, clock)
    factory = Factory(resp)
    bus = BearBus("/dev/fake", bus_ids or ids, transport_factory=factory, clock=clock, **kw)
    return bus, resp, factory, clock


def test_cycle_reads_and_writes():
    bus, resp, _, clock = make()
    bus.open()
    r = bus.cycle([0.1, 0.2, 0.3], [0.0, 0.0, 0.0])
    assert r.all_fresh and r.fault is None and r.connected
    assert r.register_names == ("present_position", "present_velocity", "present_iq")
    a = resp.model.actuators[2]
    assert a.status[bus.registers.status("goal_position").address] == pytest.approx(0.2)
    s = bus.statistics()
    assert s.cycles == s.complete_cycles == 1 and s.latency_p50_s is not None


def test_goals_validated():
    bus, *_ = make()
    bus.open()
    with pytest.raises(ValueError):
        bus.cycle([0.0, math.nan, 0.0], [0.0] * 3)
    with pytest.raises(ValueError):
        bus.cycle([0.0] * 3)


def test_corrupt_reply_is_counted_and_retried():
    bus, resp, _, _ = make(retries=1)
    bus.open()
    resp.corrupt_next = 1
    r = bus.cycle([0.0] * 3, [0.0] * 3)
    assert r.all_fresh and isinstance(r.fault, bp.BearChecksumError)
    s = bus.statistics()
    assert s.checksum_errors == 1 and s.retries == 1 and s.complete_cycles == 1


def test_missing_actuator_is_stale_and_stops_costing_retries():
    bus, resp, factory, _ = make(ids=(1, 2, 3), bus_ids=(1, 2, 3, 4), retries=2,
                                 lost_after_cycles=2)
    bus.open()
    writes = []
    for _ in range(5):
        before = factory.opened[0].writes
        r = bus.cycle([0.0] * 4, [0.0] * 4)
        writes.append(factory.opened[0].writes - before)
        assert r.fresh == (True, True, True, False)
        assert isinstance(r.fault, bp.BearTimeoutError) and r.fault.missing_ids == (4,)
    assert writes[:2] == [3, 3] and writes[2:] == [1, 1, 1]  # retries stop once it is lost
    s = bus.statistics()
    assert s.per_actuator_misses[4] == 5 and s.complete_cycles == 0
    resp.model.actuators[4] = resp.model.actuators[3].__class__(
        4, bus.registers, resp.model.actuators[3].params, 0.0)
    assert bus.cycle([0.0] * 4, [0.0] * 4).all_fresh


def test_stale_values_kept_when_reply_missing():
    bus, resp, _, clock = make(retries=0)
    bus.open()
    first = bus.cycle([0.0] * 3, [0.0] * 3)
    resp.drop_ids = {2}
    second = bus.cycle([0.0] * 3, [0.0] * 3)
    assert second.fresh == (True, False, True)
    assert second.column("present_position")[1] == first.column("present_position")[1]


def test_reconnect_with_backoff_never_raises():
    bus, resp, factory, clock = make(reconnect_min_s=0.01, reconnect_max_s=0.08,
                                     watchdog_timeout_s=0.02)
    bus.open()
    assert resp.model.actuators[1].config[0x1A] == 20_000
    factory.opened[0].close()  # the port vanishes
    r = bus.cycle([0.0] * 3, [0.0] * 3)
    assert not r.connected and isinstance(r.fault, TransportError) and not any(r.fresh)
    factory.fail = 4
    resp.model.actuators[1].config[0x1A] = 0  # actuator lost its setting meanwhile
    attempts = []
    for _ in range(200):
        clock.t += 0.005
        before = factory.fail
        r = bus.cycle([0.0] * 3, [0.0] * 3)
        attempts.append(before != factory.fail or (factory.fail == 0 and r.connected))
        if r.connected:
            break
    assert r.connected
    s = bus.statistics()
    assert s.disconnects == 1 and s.reconnects == 1 and s.reconnect_failures == 4
    # back-off grew: attempts got sparser
    assert len(attempts) > 4 + 1
    assert resp.model.actuators[1].config[0x1A] == 20_000  # watchdog re-programmed
    assert bus.cycle([0.0] * 3, [0.0] * 3).all_fresh


def test_open_fails_fast_naming_the_port():
    bus, _, factory, _ = make()
    factory.fail = 1
    with pytest.raises(PortUnavailableError, match="/dev/fake"):
        bus.open()


def test_estop_enable_disable_and_torque_state():
    bus, resp, _, _ = make()
    bus.open()
    bus.enable()
    assert set(bus.torque_state().values()) == {1}
    bus.estop()
    assert set(bus.torque_state().values()) == {3}
    r = bus.cycle([0.0] * 3, [0.0] * 3)
    assert all(r.error_flags(i) & bp.ErrorFlags.WATCHDOG for i in range(3))
    bus.disable()
    assert set(bus.torque_state().values()) == {0}
    bus.close()
    bus.estop()  # no port: counted, not raised


def test_save_config_refused_while_enabled():
    bus, resp, _, _ = make()
    bus.open()
    bus.enable()
    with pytest.raises(bp.BearError, match="refusing SAVE_CFG"):
        bus.save_config()
    bus.disable()
    bus.save_config()
    assert all(a.saves == 1 for a in resp.model.actuators.values())


def test_configure_verifies_and_gains_ride_along():
    bus, resp, _, _ = make()
    bus.open()
    bus.set_mode(3)
    bus.set_gains({"p_gain_force": [1.0, 2.0, 3.0], "d_gain_force": [0.1, 0.2, 0.3]})
    bus.cycle([0.0] * 3, [0.0] * 3)
    assert resp.model.actuators[3].config[0x10] == pytest.approx(3.0)
    assert resp.model.actuators[2].config[0x12] == pytest.approx(0.2)
    assert resp.model.actuators[1].config[0x01] == 3
    with pytest.raises(ValueError):
        bus.set_gains({"p_gain_force": [1.0, 2.0]})


def test_ping_and_missing():
    bus, _, _, _ = make(ids=(1, 2), bus_ids=(1, 2, 5))
    bus.open()
    replies = bus.ping()
    assert replies[1] is not None and replies[5] is None


def test_poll_slow_status_registers():
    bus, resp, _, _ = make(ids=(1, 2), bus_ids=(1, 2, 3))
    bus.open()
    bus.write(2, {"torque_enable": 3})
    got = bus.poll(["torque_enable", "input_voltage", "winding_temperature"])
    assert got[1][:2] == (0, 30.0) and got[2][0] == 3 and got[3] is None
    assert bus.statistics().timeouts == 1
