"""Configuration dataclasses as parameters: one schema, read from the fields themselves. No ROS.

Each field of a configuration dataclass carries, in its metadata (`param`), its description,
unit, range or choices, and whether it may change while the node runs (`tunable`: gains and
thresholds, read afresh at every tick; not: what sizes arrays, selects a gait or a variant,
or is built into something once). From a configuration object -- a tree of such dataclasses --

* `declarations` lists its parameters with nested dotted names (``pronk.thrust_extension_m``)
  and the object's values as parameter values, and
* `apply_values` builds a new object from some of those values, each checked against its field
  (type, length, range, choices), then through the dataclasses' own checks;

a value that does not fit raises ConfigError naming the dotted parameter. A node declares its
parameters from the first and builds its configuration with the second, at start and for every
change made while it runs (nabi_ros.parameters); scripts/nabi_parameters.py writes the shipped
YAML files and docs/PARAMETERS.md from the same declarations.

Parameter values are those ROS parameters hold: bool, int, float, str, a list of floats (a
fixed-length tuple of numbers: gains (x, y, z), a stance (x_m, z_m)), or a comma-separated
string (a tuple of names: ``turning_gaits: walk,pronk``). A field whose Python value may be None
names the parameter value that stands for None (`none`): a stance of [] is the model's
keyframe, a mass of 0.0 the model's own.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

from nabi_model.errors import ConfigError

SCHEMA_KEY = "nabi_param"
"""The key of a field's `Param` in its dataclasses.field metadata."""

NO_NONE = object()
"""`Param.none` of a field that is never None."""

KINDS = ("bool", "integer", "double", "string", "double array", "names")
"""The kinds of parameter a field can be (`Declaration.kind`): the ROS parameter types, and
names, a tuple of names held as one comma-separated string."""


@dataclass(frozen=True)
class Param:
    """What a configuration field is as a parameter.

    description: what it does (a line; the class docstring keeps the derivation).
    unit: its SI unit as written in the docs ("N/m", "rad/s"); "" for a pure number.
    range: (low, high) of a number, or of every element of a tuple of numbers; None: unbounded
        (or checked by the dataclass alone, as a stance's two coordinates). lo_open: the low end
        itself is refused.
    choices: the names a string, or each name of a tuple of names, may take.
    tunable: settable while the node runs (`ros2 param set`); otherwise read-only.
    none: the parameter value that stands for None (NO_NONE: the field is never None).
    length: the number of elements of a tuple of numbers (default: the default's).
    """
    description: str
    unit: str = ""
    range: tuple | None = None
    lo_open: bool = False
    choices: tuple | None = None
    tunable: bool = False
    none: Any = NO_NONE
    length: int | None = None


def param(default, description: str, unit: str = "", range: tuple | None = None, *,
          lo_open: bool = False, choices: tuple | None = None, tunable: bool = False,
          none: Any = NO_NONE, length: int | None = None):
    """A dataclass field with default `default` and its parameter schema (Param) as metadata."""
    if length is None and isinstance(default, tuple):
        length = len(default)
    return dataclasses.field(default=default, metadata={SCHEMA_KEY: Param(
        description, unit, range, lo_open, choices, tunable, none, length)})


@dataclass(frozen=True)
class Declaration:
    """One parameter of a configuration: dotted name, kind (KINDS), value, schema."""
    name: str
    kind: str
    value: Any
    param: Param


def schema_of(field: dataclasses.Field, name: str) -> Param:
    p = field.metadata.get(SCHEMA_KEY)
    if p is None:
        raise ConfigError(name, "has no parameter schema (declare the field with "
                                "nabi_model.config_schema.param)")
    return p


def _kind(field: dataclasses.Field, value, p: Param) -> str:
    t = field.type  # (a string under `from __future__ import annotations`, else the type)
    base = (t.__name__ if isinstance(t, type) else str(t)).replace("| None", "").replace("None |", "").strip()
    if base in ("bool", "int", "float", "str"):
        return {"bool": "bool", "int": "integer", "float": "double", "str": "string"}[base]
    sample = p.none if value is None else value
    if isinstance(sample, (tuple, list)):
        return "names" if p.choices is not None else "double array"
    raise ConfigError(field.name, f"no parameter kind for a field of type {field.type}")


def to_parameter(kind: str, value, p: Param):
    """A field's value as its parameter value."""
    if value is None:
        return list(p.none) if isinstance(p.none, (tuple, list)) else p.none
    if kind == "double array":
        return [float(v) for v in value]
    if kind == "names":
        return ",".join(value)
    if kind == "double":
        return float(value)
    return value


def declarations(config, prefix: str = "") -> list[Declaration]:
    """Every parameter of a configuration object (nested dataclasses: dotted names, `prefix`
    before each), in field order, with the object's values."""
    out = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        name = prefix + f.name
        if dataclasses.is_dataclass(value):
            out += declarations(value, name + ".")
            continue
        p = schema_of(f, name)
        kind = _kind(f, value, p)
        out.append(Declaration(name, kind, to_parameter(kind, value, p), p))
    return out


def _bounds_text(p: Param) -> str:
    lo, hi = p.range
    return f"{'(' if p.lo_open else '['}{lo:g}, {hi:g}]"


def _check_number(name: str, value, p: Param, integer: bool = False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            (integer and not isinstance(value, int)):
        raise ConfigError(name, f"must be {'an integer' if integer else 'a number'}, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(name, f"must be finite, got {value!r}")
    if p.range is not None:
        lo, hi = p.range
        if value < lo or value > hi or (p.lo_open and value == lo):
            raise ConfigError(name, f"must be in {_bounds_text(p)}, got {value!r}")
    return value if integer else float(value)


def from_parameter(name: str, kind: str, value, p: Param):
    """A parameter value as the field's value, checked against its schema (ConfigError naming
    `name` otherwise)."""
    if p.none is not NO_NONE and not isinstance(value, bool):
        none = list(p.none) if isinstance(p.none, (tuple, list)) else p.none
        if (list(value) if isinstance(value, (tuple, list)) or hasattr(value, "tolist") else value) == none:
            return None
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(name, f"must be true or false, got {value!r}")
        return value
    if kind in ("integer", "double"):
        return _check_number(name, value, p, integer=kind == "integer")
    if kind == "string":
        if not isinstance(value, str):
            raise ConfigError(name, f"must be a string, got {value!r}")
        if p.choices is not None and value not in p.choices:
            raise ConfigError(name, f"{value!r} is not one of {tuple(p.choices)}")
        return value
    if kind == "names":
        if not isinstance(value, str):
            raise ConfigError(name, f"must be names separated by commas, got {value!r}")
        names = tuple(v.strip() for v in value.split(",") if v.strip())
        for v in names:
            if v not in p.choices:
                raise ConfigError(name, f"{v!r} is not one of {tuple(p.choices)}")
        return names
    # a double array: a list, tuple or the array.array rclpy gives
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise ConfigError(name, f"must be a list of {p.length} numbers, got {value!r}")
    values = list(value)
    if p.length is not None and len(values) != p.length:
        raise ConfigError(name, f"must be a list of {p.length} numbers, got {values!r}")
    return tuple(_check_number(f"{name}[{i}]", v, p) for i, v in enumerate(values))


def check_fields(obj) -> None:
    """Every field of dataclass `obj` that is not itself a dataclass against its schema (type,
    length, range, choices); ConfigError naming the first that does not fit. For a dataclass
    whose own checks are its schema (a __post_init__ calls this, then checks what spans fields)."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            continue
        p = schema_of(f, f.name)
        if value is None and p.none is not NO_NONE:
            continue
        kind = _kind(f, value, p)
        if kind == "names" and isinstance(value, tuple):
            value = ",".join(value)
        from_parameter(f.name, kind, value, p)


def _rekeyed(err: ConfigError, prefix: str) -> ConfigError:
    """A dataclass's own error (keyed by its class's prefix, "hop.x") under the name of the
    parameter ("pronk.x")."""
    tail = err.key.split(".", 1)[1] if "." in err.key else err.key
    return ConfigError(prefix + tail, str(err).split(": ", 1)[-1])


def apply_values(config, values: Mapping[str, Any], prefix: str = ""):
    """`config` with the parameters in `values` ({dotted name: parameter value}, names relative
    to `prefix`) replaced, each checked against its field's schema, then through the
    dataclasses' own checks. A name that is not a parameter of `config` or a value that does
    not fit raises ConfigError naming the parameter (`prefix` + name)."""
    fields = {f.name: f for f in dataclasses.fields(config)}
    own, groups = {}, {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        f = fields.get(head)
        current = getattr(config, head) if f is not None else None
        nested = dataclasses.is_dataclass(current)
        if f is None or nested != bool(rest):
            raise ConfigError(prefix + key, "not a parameter of this configuration")
        if nested:
            groups.setdefault(head, {})[rest] = value
        else:
            p = schema_of(f, prefix + key)
            own[head] = from_parameter(prefix + key, _kind(f, current, p), value, p)
    for head, sub in groups.items():
        own[head] = apply_values(getattr(config, head), sub, f"{prefix}{head}.")
    if not own:
        return config
    try:
        return dataclasses.replace(config, **own)
    except ConfigError as err:
        raise (_rekeyed(err, prefix) if prefix else err) from None


def changed(old, new) -> list[tuple[str, Any, Any]]:
    """(dotted name, old value, new value) of each parameter whose value differs between two
    objects of one tree, as parameter values."""
    before = {d.name: d.value for d in declarations(old)}
    return [(d.name, before.get(d.name), d.value) for d in declarations(new)
            if before.get(d.name) != d.value]


def _replaced_leaf(config, name: str, value):
    """`config` with the field at dotted `name` set to `value` through dataclasses.replace
    alone: the dataclasses' own checks run, the schema's do not."""
    head, _, rest = name.partition(".")
    if rest:
        return dataclasses.replace(config, **{head: _replaced_leaf(getattr(config, head), rest, value)})
    return dataclasses.replace(config, **{head: value})


def _refused(config, name: str, value) -> bool:
    """Whether the dataclasses' own checks refuse `value` at `name` naming that field (an error
    naming another field, a bound that depends on it, is not this field's)."""
    field = name.rsplit(".", 1)[-1]
    try:
        _replaced_leaf(config, name, value)
    except ConfigError as err:
        return err.key.rsplit(".", 1)[-1].split("[")[0] == field
    return False


def range_disagreements(config, cross_field: tuple = ()) -> list[str]:
    """Where the schema's range of a number (or of a tuple's first element) and the
    dataclasses' own checks disagree, one line each: a value just beyond a finite bound (the
    low bound itself where it is open) that the dataclass accepts, or a value at a closed bound
    that it refuses naming the field. Names in `cross_field` (a bound that depends on another
    field) are checked beyond their bounds only. The schema is what the parameters show and
    check; the dataclasses' checks are what every other construction runs."""
    out = []
    for d in declarations(config):
        p = d.param
        if p.range is None or d.kind not in ("double", "integer", "double array"):
            continue
        current = getattr(_leaf_owner(config, d.name), d.name.rsplit(".", 1)[-1])
        if current is None:
            continue

        def at(v):
            if d.kind == "integer":
                return int(v)
            return (float(v), *current[1:]) if d.kind == "double array" else float(v)
        for bound, sign in ((p.range[0], -1), (p.range[1], +1)):
            if not math.isfinite(bound):
                continue
            step = 1 if d.kind == "integer" else max(abs(bound) * 1e-6, 1e-9)
            open_low = sign < 0 and p.lo_open
            beyond = bound if open_low else bound + sign * step
            if not _refused(config, d.name, at(beyond)):
                out.append(f"{d.name}: {at(beyond)!r} passes the dataclass, outside the schema's "
                           f"{_bounds_text(p)}")
            if not open_low and d.name not in cross_field and _refused(config, d.name, at(bound)):
                out.append(f"{d.name}: {at(bound)!r}, inside the schema's {_bounds_text(p)}, is "
                           "refused by the dataclass")
    return out


def _leaf_owner(config, name: str):
    for part in name.split(".")[:-1]:
        config = getattr(config, part)
    return config
