"""The reconnecting-transport base both drivers share: back-off schedule, counters, late writes.

A fake clock and a factory that fails on demand: no port, no time, no threads.
"""
import pytest

from nabi_hw.drivers.bear_bus import BearBus
from nabi_hw.drivers.reconnect import ReconnectingTransport
from nabi_hw.drivers.transport import PortUnavailableError, ScriptedTransport, TransportError
from nabi_hw.drivers.vn100 import Vn100


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Factory:
    """Opens a ScriptedTransport, or fails while ``failing``."""

    def __init__(self) -> None:
        self.failing = False
        self.opened: list[ScriptedTransport] = []

    def __call__(self, path: str, baudrate: int, timeout_s: float) -> ScriptedTransport:
        if self.failing:
            raise PortUnavailableError(path, "gone")
        tr = ScriptedTransport(lambda request: b"", path)
        self.opened.append(tr)
        return tr


class Port(ReconnectingTransport):
    """The smallest driver: opens at once, reopens whenever the back-off allows."""

    def open(self) -> None:
        self._transport = self._factory(self.port, 115200, 0.01)
        self._ever_opened = True

    def try_reconnect(self) -> bool:
        now = self._reconnect_clock()
        if not self._reconnect_due(now):
            return False
        try:
            self._transport = self._factory(self.port, 115200, 0.01)
        except TransportError as exc:
            self._reconnect_failed(now, exc)
            return False
        self._reconnected()
        return True


def make_port():
    clock, factory = Clock(), Factory()
    port = Port("/dev/fake", factory, reconnect_min_s=0.05, reconnect_max_s=0.3, clock=clock)
    return port, clock, factory


def test_back_off_doubles_to_the_maximum_and_a_success_resets_it():
    port, clock, factory = make_port()
    with port:
        port._lost(TransportError("/dev/fake", "EIO"))
        assert port._transport is None and port.disconnects == 1
        assert isinstance(port.last_fault, TransportError)
        factory.failing = True
        waits = []
        start = clock.now
        for _ in range(5):
            clock.now = port._next_reconnect_s - 1e-6
            assert not port.try_reconnect()  # not due yet: no attempt, nothing counted
            clock.now = port._next_reconnect_s
            waits.append(round(clock.now - start, 9))
            start = clock.now
            assert not port.try_reconnect()
        assert waits == [0.05, 0.1, 0.2, 0.3, 0.3]  # reconnect_min_s after the loss, then x2
        assert port.reconnect_failures == 5 and port.reconnects == 0
        assert isinstance(port.last_fault, PortUnavailableError)
        factory.failing = False
        clock.now = port._next_reconnect_s
        assert port.try_reconnect() and port.reconnects == 1
        port._lost(TransportError("/dev/fake", "EIO"))  # the next loss starts anew
        assert port._next_reconnect_s == pytest.approx(clock.now + 0.05)
        assert port.disconnects == 2
    assert port._transport is None  # closed on leaving the with block


def test_late_writes_survive_the_transports_they_were_counted_on():
    port, clock, factory = make_port()
    port.open()
    factory.opened[-1].late_writes = 3
    port._lost(TransportError("/dev/fake", "EIO"))
    clock.now = port._next_reconnect_s
    assert port.try_reconnect()
    factory.opened[-1].late_writes = 2
    assert port.late_writes == 5
    port.close()
    assert port.late_writes == 5 and all(tr.closed for tr in factory.opened)


@pytest.mark.parametrize("kwargs, match", [
    (dict(port=""), "non-empty path"),
    (dict(reconnect_min_s=0.0), "reconnect_min_s"),
    (dict(reconnect_min_s=2.0, reconnect_max_s=1.0), "reconnect_min_s"),
])
def test_bad_arguments_are_refused(kwargs, match):
    args = dict(port="/dev/fake", transport_factory=None, reconnect_min_s=0.05,
                reconnect_max_s=1.0, clock=Clock())
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Port(args.pop("port"), args.pop("transport_factory"), **args)


def test_both_drivers_are_reconnecting_transports():
    assert issubclass(BearBus, ReconnectingTransport) and issubclass(Vn100, ReconnectingTransport)
    factory = Factory()
    for driver in (BearBus("/dev/a", (1, 2, 3), transport_factory=factory),
                   Vn100("/dev/b", transport_factory=factory)):
        assert (driver.disconnects, driver.reconnects, driver.reconnect_failures) == (0, 0, 0)
        s = driver.statistics()
        assert (s.disconnects, s.reconnects, s.reconnect_failures, s.late_writes) == (0, 0, 0, 0)
