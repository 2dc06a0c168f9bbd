"""Clock offset estimation from sensor stamps and bursty receive times."""
import random

from nabi_hw.core.clock_sync import ClockOffsetEstimator


def test_min_filter_removes_burst_delay():
    est = ClockOffsetEstimator(window_ns=1_000_000_000)
    rng = random.Random(0)
    offset = 5_000_000_000
    period = 2_500_000
    stamps = []
    for k in range(2000):
        sensor = k * period
        delay = rng.choice([0, 0, 100_000, 1_000_000, 4_000_000])  # bursts up to 4 ms
        stamps.append(est.update(sensor, sensor + offset + delay + 50_000))
    tail = stamps[500:]
    steps = [b - a for a, b in zip(tail, tail[1:])]
    assert all(s == period for s in steps)
    assert est.offset_ns == offset + 50_000


def test_reset_when_sensor_clock_jumps_back():
    est = ClockOffsetEstimator()
    est.update(10_000_000, 20_000_000)
    est.update(1_000, 30_000_000)
    assert est.resets == 1 and est.offset_ns == 30_000_000 - 1_000


def test_stamps_never_go_backwards_when_the_offset_estimate_drops():
    est = ClockOffsetEstimator()
    # late samples first (10 ms delay), then one with almost no delay lowers the estimate
    out = [est.update(k * 2_500_000, k * 2_500_000 + 10_000_000) for k in range(4)]
    out.append(est.update(4 * 2_500_000, 4 * 2_500_000 + 100_000))
    out += [est.update(k * 2_500_000, k * 2_500_000 + 100_000) for k in range(5, 12)]
    assert all(b > a for a, b in zip(out, out[1:]))
    assert out[-1] == 11 * 2_500_000 + 100_000  # caught up with the better estimate
