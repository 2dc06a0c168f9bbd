"""Keyboard teleop logic: key presses to a velocity command and gait requests. No ROS, no terminal.

`KeyDecoder` turns the bytes a terminal in raw mode sends into key names (arrow keys arrive as
escape sequences, split across reads at times); `KeyTeleop` turns key names into the command
(forward speed linear.x in m/s, yaw rate angular.z in rad/s), stepped and clamped to
`TeleopLimits`, and into gait switch requests. The node (`nabi_bringup.teleop`) publishes the
command at a fixed rate and calls `gait/set`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from nabi_model.errors import ConfigError

ARROWS = {"A": "up", "B": "down", "C": "right", "D": "left"}

# key name -> action; letters for every action so it works without arrow keys
BINDINGS = {
    "w": "faster", "up": "faster",
    "s": "slower", "down": "slower",
    "a": "turn_left", "left": "turn_left",
    "d": "turn_right", "right": "turn_right",
    " ": "stop", "x": "stop",
    "q": "quit", "ctrl-c": "quit", "ctrl-d": "quit",
}
DEFAULT_GAIT_KEYS = {"1": "passive", "2": "stand", "3": "pronk", "4": "jump", "5": "walk", "6": "sit"}


@dataclass(frozen=True)
class TeleopLimits:
    max_linear_m_s: float = 0.5
    max_angular_rad_s: float = 1.0
    linear_step_m_s: float = 0.05
    angular_step_rad_s: float = 0.1

    def __post_init__(self):
        for key in ("max_linear_m_s", "max_angular_rad_s", "linear_step_m_s", "angular_step_rad_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(key, f"must be a positive finite number, got {value!r}")
        if self.linear_step_m_s > self.max_linear_m_s or self.angular_step_rad_s > self.max_angular_rad_s:
            raise ConfigError("linear_step_m_s", "a step must not exceed its limit")


@dataclass(frozen=True)
class Command:
    linear_x_m_s: float = 0.0
    angular_z_rad_s: float = 0.0


@dataclass(frozen=True)
class KeyResult:
    """What one key did: the action name ('' for an unbound key), a gait to request, quit."""
    action: str
    gait: str | None = None
    quit: bool = False


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


class KeyTeleop:
    def __init__(self, limits: TeleopLimits = TeleopLimits(), gait_keys: dict[str, str] | None = None):
        self.limits = limits
        self.gait_keys = dict(DEFAULT_GAIT_KEYS if gait_keys is None else gait_keys)
        clash = set(self.gait_keys) & set(BINDINGS)
        if clash:
            raise ConfigError("gait_keys", f"keys {sorted(clash)} are already bound to motion")
        self.command = Command()

    def press(self, key: str) -> KeyResult:
        if key in self.gait_keys:
            return KeyResult("gait", gait=self.gait_keys[key])
        action = BINDINGS.get(key.lower() if len(key) == 1 else key, "")
        lim, c = self.limits, self.command
        # Round to the step grid so repeated presses land on exact values (0.1 + 0.2 != 0.3).
        if action in ("faster", "slower"):
            sign = 1.0 if action == "faster" else -1.0
            v = _clamp(round((c.linear_x_m_s + sign * lim.linear_step_m_s) / lim.linear_step_m_s)
                       * lim.linear_step_m_s, lim.max_linear_m_s)
            self.command = Command(v, c.angular_z_rad_s)
        elif action in ("turn_left", "turn_right"):  # REP-103: +z (counter-clockwise) is left
            sign = 1.0 if action == "turn_left" else -1.0
            w = _clamp(round((c.angular_z_rad_s + sign * lim.angular_step_rad_s) / lim.angular_step_rad_s)
                       * lim.angular_step_rad_s, lim.max_angular_rad_s)
            self.command = Command(c.linear_x_m_s, w)
        elif action in ("stop", "quit"):
            self.command = Command()
        return KeyResult(action, quit=action == "quit")

    def help_lines(self) -> list[str]:
        lim = self.limits
        gaits = "  ".join(f"{k} {g}" for k, g in sorted(self.gait_keys.items()))
        return [
            "NABi-2 keyboard teleop (publishes cmd_vel)",
            f"  w / up     faster  (+{lim.linear_step_m_s:g} m/s, at most {lim.max_linear_m_s:g} m/s)",
            f"  s / down   slower  (-{lim.linear_step_m_s:g} m/s, at least -{lim.max_linear_m_s:g} m/s)",
            f"  a / left   turn left   (+{lim.angular_step_rad_s:g} rad/s, at most {lim.max_angular_rad_s:g} rad/s)",
            f"  d / right  turn right  (-{lim.angular_step_rad_s:g} rad/s)",
            "  space / x  stop",
            f"  gaits:     {gaits}",
            "  q / Ctrl-C quit (sends a zero command first)",
        ]


class KeyDecoder:
    """Bytes from a raw-mode terminal -> key names ('w', ' ', 'up', 'ctrl-c', 'esc', ...)."""

    def __init__(self):
        self._pending = b""

    def feed(self, data: bytes) -> list[str]:
        buf = self._pending + data
        self._pending = b""
        keys = []
        i = 0
        while i < len(buf):
            b = buf[i]
            if b == 0x1B:  # ESC: alone, or the start of CSI / SS3 (ESC [ A, ESC O A)
                if i + 1 >= len(buf):
                    self._pending = buf[i:]  # maybe split across reads; flush() decides
                    break
                if buf[i + 1] in (ord("["), ord("O")):
                    if i + 2 >= len(buf):
                        self._pending = buf[i:]
                        break
                    keys.append(ARROWS.get(chr(buf[i + 2]), "unknown"))
                    i += 3
                    continue
                keys.append("esc")
                i += 1
                continue
            if b == 0x03:
                keys.append("ctrl-c")
            elif b == 0x04:
                keys.append("ctrl-d")
            elif 0x20 <= b < 0x7F:
                keys.append(chr(b))
            i += 1
        return keys

    def flush(self) -> list[str]:
        """A lone ESC with nothing after it (called when input went quiet) is the Esc key."""
        pending, self._pending = self._pending, b""
        return ["esc"] if pending == b"\x1b" else []
