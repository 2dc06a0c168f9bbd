"""HalfMerger: one view from two chains only when both halves are there and close in time."""
import pytest

from nabi_model.names import LEG_NAMES

from nabi_hw.merge import HalfMerger


def test_combines_in_part_order_with_the_oldest_stamp():
    m = HalfMerger(LEG_NAMES, max_skew_s=0.005)
    m.offer("back", 10.002, "B")
    assert m.combine() is None and m.skipped_missing == 1
    m.offer("front", 10.000, "F")
    assert m.combine() == (10.000, ("F", "B"))
    assert m.last_skew_s == pytest.approx(0.002)


def test_a_stale_half_stops_the_combined_view():
    m = HalfMerger(LEG_NAMES, max_skew_s=0.005)
    m.offer("front", 1.0, "F0")
    m.offer("back", 1.0, "B0")
    assert m.combine() is not None
    for k in range(1, 5):  # the back chain stops; the front goes on
        m.offer("front", 1.0 + 0.004 * k, f"F{k}")
    assert m.combine() is None and m.skipped_skew == 1
    m.offer("back", 1.015, "B1")
    assert m.combine() == (1.015, ("F4", "B1"))


def test_older_offers_are_ignored_and_bad_parts_refused():
    m = HalfMerger(LEG_NAMES, max_skew_s=0.01)
    m.offer("front", 2.0, "new")
    m.offer("front", 1.0, "old")  # out-of-order delivery
    m.offer("back", 2.0, "B")
    assert m.combine() == (2.0, ("new", "B"))
    with pytest.raises(KeyError):
        m.offer("left", 0.0, None)
    with pytest.raises(ValueError):
        HalfMerger(("front", "front"), 0.01)
    with pytest.raises(ValueError):
        HalfMerger(LEG_NAMES, 0.0)


def test_take_new_gives_each_half_once_whichever_chain_completes_the_set():
    m = HalfMerger(LEG_NAMES, max_skew_s=0.005)
    m.offer("front", 1.000, "F0")
    assert m.take_new() is None                      # the back half has never come
    m.offer("back", 1.001, "B0")
    assert m.take_new() == (1.000, ("F0", "B0"))     # the back half completed the set
    assert m.take_new() is None                      # nothing new: no second message
    m.offer("front", 1.002, "F1")
    assert m.take_new() is None                      # only the front is new
    m.offer("back", 1.003, "B1")
    assert m.take_new() == (1.002, ("F1", "B1"))
    m.offer("back", 1.005, "B2")
    m.offer("front", 1.004, "F2")
    assert m.take_new() == (1.004, ("F2", "B2"))     # the front completed it this time
    assert m.combined == 3


def test_take_new_uses_up_a_set_that_is_too_far_apart():
    m = HalfMerger(LEG_NAMES, max_skew_s=0.005)
    m.offer("front", 1.0, "F0")
    m.offer("back", 1.0, "B0")
    assert m.take_new() is not None
    m.offer("front", 1.020, "F1")
    m.offer("back", 1.002, "B1")                     # the back chain was held up
    assert m.take_new() is None and m.skipped_skew == 1
    m.offer("front", 1.022, "F2")
    assert m.take_new() is None                      # the held-up half is not used again
    m.offer("back", 1.021, "B2")
    assert m.take_new() == (1.021, ("F2", "B2"))


def test_two_drifting_chains_give_new_stamps_only():
    """Two 500 Hz loops whose phases drift past each other (as two processes' deadline
    schedules do): combining on the front's schedule repeats a back half, and so a stamp;
    take_new, asked after every offer of either chain, never does."""
    on_schedule = HalfMerger(LEG_NAMES, max_skew_s=0.005)
    on_arrival = HalfMerger(LEG_NAMES, max_skew_s=0.005)
    period = 0.002
    events = [(k * period, "front") for k in range(1, 500)]
    events += [(k * period * 1.013 + 0.0007, "back") for k in range(1, 494)]  # 1.3 % slower
    events.sort()
    scheduled, arrived = [], []
    for t, part in events:
        for m in (on_schedule, on_arrival):
            m.offer(part, t, part)
        if part == "front":
            out = on_schedule.combine()
            if out is not None:
                scheduled.append(out[0])
        out = on_arrival.take_new()
        if out is not None:
            arrived.append(out[0])
    repeats = lambda stamps: sum(b <= a for a, b in zip(stamps, stamps[1:]))  # noqa: E731
    assert repeats(scheduled) > 0
    assert repeats(arrived) == 0
    assert len(arrived) >= 490  # one view per half of the slower chain (less any skewed set)
