"""NABi-2 hardware managers: BEAR actuator bus and VN-100 IMU protocol cores, serial drivers,
byte-level device emulators, and the nodes that own them."""
