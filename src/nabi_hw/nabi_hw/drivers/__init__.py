"""Serial drivers (pyserial) on the protocol cores: :mod:`.bear_bus` and :mod:`.vn100`.

No ROS here either: a node owns a driver object and calls it from its loop.
"""
