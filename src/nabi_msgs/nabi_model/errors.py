"""The project's exception hierarchy: every error we raise on purpose derives from NabiError."""


class NabiError(Exception):
    """Base of every error the NABi-2 stack raises on purpose."""


class ConfigError(NabiError, ValueError):
    """A configuration value is missing, of the wrong type or out of range.

    Attributes:
        key: dotted name of the offending key, e.g. ``"chains.front.port"``.
    """

    def __init__(self, key: str, message: str):
        super().__init__(f"{key}: {message}")
        self.key = key


class ModelError(NabiError):
    """The robot model file is missing or does not have what the stack relies on."""
