"""Validation helpers and the Stance type shared by the gait controller's configuration
dataclasses. No ROS.

A wrong value raises `nabi_model.errors.ConfigError` naming the dotted key
(``"pronk.thrust_extension_m"``), so a YAML file or a ROS parameter that is out of range is
rejected loudly at start-up (STYLE.md 5, 9).
"""
from __future__ import annotations

import math
from typing import Any

from nabi_model.errors import ConfigError

Stance = tuple  # (x_m, z_m) of the front foot in H; the back foot is (-x_m, z_m)


def check_number(prefix: str, key: str, value: Any, lo: float = -math.inf, hi: float = math.inf,
           lo_open: bool = False) -> None:
    name = f"{prefix}.{key}" if prefix else key
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(name, f"must be a finite number, got {value!r}")
    if value < lo or value > hi or (lo_open and value == lo):
        bracket = "(" if lo_open else "["
        raise ConfigError(name, f"must be in {bracket}{lo}, {hi}], got {value!r}")


def check_stance(prefix: str, key: str, value: Any, optional: bool = True) -> None:
    name = f"{prefix}.{key}"
    if value is None and optional:
        return
    if not (isinstance(value, (tuple, list)) and len(value) == 2):
        raise ConfigError(name, f"must be (x_m, z_m) of the front foot in H, got {value!r}")
    check_number(prefix, f"{key}[0]", value[0], 0.0, 0.7, lo_open=True)
    check_number(prefix, f"{key}[1]", value[1], -0.8, -0.1)


def check_gain3(prefix: str, key: str, value: Any) -> None:
    if not (isinstance(value, (tuple, list)) and len(value) == 3):
        raise ConfigError(f"{prefix}.{key}", f"must be three gains (x, y, z), got {value!r}")
    for i, v in enumerate(value):
        check_number(prefix, f"{key}[{i}]", v, 0.0)


class Validated:
    """Mixin: `_validate(prefix)` runs the dataclass's own checks under a dotted prefix."""

    _prefix = ""

    def __post_init__(self):
        self._validate(self._prefix)

    def _validate(self, prefix: str) -> None:  # pragma: no cover - overridden
        raise NotImplementedError
