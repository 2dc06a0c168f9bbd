"""NABi-2 MuJoCo simulation: the physics and actuator core and the node that stands in for the
hardware managers.

MuJoCo picks its off-screen GL backend once, when it is first imported; headless rendering
(nabi_sim.core.render) needs EGL on a machine with no display. So, before any submodule imports
mujoco, choose EGL when nothing else was chosen, there is no display, and libEGL exists.
"""
import ctypes.util as _ctypes_util
import os as _os

if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY") and _ctypes_util.find_library("EGL"):
    _os.environ["MUJOCO_GL"] = "egl"
