"""One consistent view from the halves of two limb chains (no ROS).

Each chain's manager owns its own bus and loop, so the two legs are measured by two processes
at slightly different instants. Each publishes its half (``hw/<chain>/joint_states``, three
joints); the manager of the chain named by ``joint_states.merged_by`` combines the newest half
of every chain into ``joint_states`` (six joints, JOINT_NAMES order) -- only when every half is
present and their stamps lie within ``max_skew_s`` of each other. The combined stamp is the
*oldest* half's stamp: the message is never claimed to be newer than any of its data. When a
chain stops publishing (its bus faulted, its process died) the skew grows past the bound and
the combined topic stops: a consumer never receives six joints of which three are stale.

Two ways to take the view: :meth:`HalfMerger.combine` gives the newest halves whenever asked
(the slow actuator_status view); :meth:`HalfMerger.take_new` gives each half once, as soon as the
last of a new set has arrived, whichever chain delivered it -- the joint_states view. Combining on
one chain's schedule instead repeats the other half whenever the two free-running loops drift
past each other: measured in HIL (two chains at 500 Hz), 19 % of the combined messages carried
the previous one's stamp and the controller, which ticks on new states, took about 390 of 480.
"""
from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import Any


class HalfMerger:
    """The newest part per source; :meth:`combine` gives them together when consistent.

    Args:
        parts: the sources in output order (e.g. LEG_NAMES).
        max_skew_s: largest allowed difference between the parts' stamps.

    Thread-safe: :meth:`offer` may be called from a subscription callback while the loop
    calls :meth:`combine`.
    """

    def __init__(self, parts: Sequence[str], max_skew_s: float):
        if not parts or len(set(parts)) != len(parts):
            raise ValueError(f"parts must be distinct names, got {parts!r}")
        if not max_skew_s > 0:
            raise ValueError(f"max_skew_s must be > 0, got {max_skew_s}")
        self.parts = tuple(parts)
        self.max_skew_s = max_skew_s
        self._latest: dict[str, tuple[float, Any]] = {}
        self._lock = threading.Lock()
        self._taken: dict[str, float] = {}
        self.combined = 0
        self.skipped_missing = 0
        self.skipped_skew = 0
        self.last_skew_s: float | None = None

    def offer(self, part: str, stamp_s: float, payload: Any) -> None:
        """Store the newest payload of ``part`` (an older stamp than the stored one is ignored)."""
        if part not in self.parts:
            raise KeyError(f"unknown part {part!r}; parts are {self.parts}")
        with self._lock:
            old = self._latest.get(part)
            if old is None or stamp_s >= old[0]:
                self._latest[part] = (stamp_s, payload)

    def combine(self) -> tuple[float, tuple[Any, ...]] | None:
        """``(oldest stamp, payloads in parts order)``, or None when a part is missing or the
        stamps spread more than ``max_skew_s``."""
        with self._lock:
            latest = dict(self._latest)
        stamps = self._stamps(latest)
        return None if stamps is None else self._view(latest, stamps)

    def take_new(self) -> tuple[float, tuple[Any, ...]] | None:
        """As :meth:`combine`, but only when every part has a newer payload than the one it had in
        the last view taken: a half goes out in one view at most. Atomic: when two threads call
        it for the same set (one after offering its own half, one after receiving the other's),
        exactly one gets the view. A set whose stamps spread more than ``max_skew_s`` is
        counted (``skipped_skew``) and used up, so the next view waits for new halves."""
        with self._lock:
            latest = self._latest
            stamps = self._stamps(latest)
            if stamps is None:
                return None
            taken = self._taken
            if taken and any(s <= taken[p] for p, s in zip(self.parts, stamps)):
                return None  # a half not renewed since the last view: wait for it
            self._taken = dict(zip(self.parts, stamps))
            return self._view(latest, stamps)

    def _stamps(self, latest: dict) -> list[float] | None:
        """Every part's stamp in parts order, or None (counted) when a part has never come."""
        if len(latest) < len(self.parts):
            self.skipped_missing += 1
            return None
        return [latest[p][0] for p in self.parts]

    def _view(self, latest: dict, stamps: list[float]) -> tuple[float, tuple[Any, ...]] | None:
        """The combined view of these parts, or None (counted) when they lie too far apart."""
        skew = max(stamps) - min(stamps)
        self.last_skew_s = skew
        if skew > self.max_skew_s:
            self.skipped_skew += 1
            return None
        self.combined += 1
        return min(stamps), tuple(latest[p][1] for p in self.parts)
