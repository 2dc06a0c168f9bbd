"""Import nabi_sim before any test module imports mujoco, so that MuJoCo picks EGL for headless
rendering (see nabi_sim/__init__.py)."""
import nabi_sim  # noqa: F401
