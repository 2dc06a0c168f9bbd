"""Serial drivers (pyserial) on the protocol cores: :mod:`.bear_bus` and :mod:`.vn100`, both on
the reconnecting port of :mod:`.reconnect` over a byte transport (:mod:`.transport`).

No ROS here either: a node owns a driver object and calls it from its loop.
"""
