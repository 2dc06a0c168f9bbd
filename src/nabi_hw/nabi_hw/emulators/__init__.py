"""Byte-level device emulators on pseudo-terminals, for tests and development without the robot.

``python -m nabi_hw.emulators.bear`` and ``python -m nabi_hw.emulators.vn100`` run them as
processes; :class:`nabi_hw.emulators.bear.BearEmulator` and
:class:`nabi_hw.emulators.vn100.Vn100Emulator` run them in a thread.
"""
