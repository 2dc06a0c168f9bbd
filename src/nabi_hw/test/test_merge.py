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
