"""A node's parameters from one declaration table, and the `--help` that prints that table.

Every NABi-2 node lists its parameters once, in a class attribute::

    PARAMS = {name: (default, description, bounds), ...}

bounds: (low, high) for a number (the descriptor's range: rclpy refuses a value outside it), the
choices of a string (checked after the declaration: NabiError naming the parameter), or None. A
list default is a string array (declared by type: an empty list names no type). The node
declares the whole table with `declare_parameters` (read-only, described); `--help` prints the
same table before rclpy.init, without building the node or starting anything, so what it shows
is what the node declares; `reject_undocumented_parameters` stops a node (run_node, at start)
that declares a parameter its table lacks, so the two cannot drift apart, and
`reject_undeclared_overrides` one that was given a parameter it does not declare (a misspelt
key); `check_parameters` does both.

A configuration dataclass tree (nabi_model.config_schema: every field with its description,
unit, range or choices, and whether it is tunable) joins the table through `config_parameters`:
nested dotted names (``pronk.thrust_extension_m``), each entry a `Spec` with the unit in its
description and its tunable flag. Tunable parameters are declared writable, the rest read-only
(rclpy refuses a set of those, naming them, as it refuses a wrong type or a number out of the
descriptor's range); `ConfigTuning` validates a set of tunable ones into a new configuration
object in the set-parameters callback (refused with the reason otherwise) and keeps it for the
node's loop, which takes it between two ticks (`ConfigTuning.take`).
"""
from __future__ import annotations

import sys
import textwrap
from typing import Any, NamedTuple

from nabi_model.errors import ConfigError, NabiError

HELP_OPTIONS = ("-h", "--help")

RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")
"""The parameters rclpy declares on every node itself (Jazzy)."""

_TYPE_NAMES = ((bool, "boolean"), (int, "integer"), (float, "double"), (str, "string"))


class Spec(NamedTuple):
    """One entry of a node's parameter table (a plain (default, description, bounds) tuple is
    one with tunable False). type: the ROS type name where the default does not tell it (an
    empty list: "double array"; a list is a string array unless its elements are numbers)."""
    default: Any
    description: str
    bounds: Any = None
    tunable: bool = False
    type: str = ""


def spec(entry) -> Spec:
    """A table entry as a Spec."""
    return entry if isinstance(entry, Spec) else Spec(*entry)


def declare_parameter(node, name: str, default, descriptor):
    """node.declare_parameter(...).value, with rclpy's wrong-type and out-of-range refusals
    turned into a NabiError that names the parameter (run_node prints it in one line, exit 2)
    instead of a traceback."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    try:
        return node.declare_parameter(name, default, descriptor).value
    except InvalidParameterTypeException as exc:
        hint = " (a float needs a decimal point: 0.0, not 0)" if isinstance(default, float) else ""
        raise NabiError(f"parameter {name}: {exc}{hint}") from None
    except InvalidParameterValueException as exc:
        raise NabiError(f"parameter {name}: {exc}") from None


def declare_parameters(node, table: dict) -> dict:
    """Declare every parameter of `table` on `node` (described, with its range; read-only unless
    its Spec is tunable) and return {name: value} (an array as a list). A string outside its
    choices, a wrong type or a value out of range raises NabiError naming the parameter
    (run_node: one line, exit 2)."""
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    ParameterType)
    from rclpy.parameter import Parameter

    arrays = {"string array": (ParameterType.PARAMETER_STRING_ARRAY, Parameter.Type.STRING_ARRAY),
              "double array": (ParameterType.PARAMETER_DOUBLE_ARRAY, Parameter.Type.DOUBLE_ARRAY)}
    values = {}
    for name, entry in table.items():
        entry = spec(entry)
        default, bounds = entry.default, entry.bounds
        descriptor = ParameterDescriptor(description=entry.description, read_only=not entry.tunable)
        if isinstance(default, list):
            message_type, ros_type = arrays[type_name(entry)]
            if default:  # (the list's type from its elements)
                value = declare_parameter(node, name, default, descriptor)
            else:  # an empty list has none: declared by type
                descriptor.type = message_type
                value = declare_parameter(node, name, ros_type, descriptor)
            values[name] = ([str(v) for v in (value or []) if str(v)]
                            if ros_type == Parameter.Type.STRING_ARRAY else list(value or []))
            continue
        if _is_range(bounds) and isinstance(default, float):
            descriptor.floating_point_range = [FloatingPointRange(from_value=bounds[0], to_value=bounds[1])]
        elif _is_range(bounds) and isinstance(default, int) and not isinstance(default, bool):
            descriptor.integer_range = [IntegerRange(from_value=bounds[0], to_value=bounds[1], step=1)]
        value = declare_parameter(node, name, default, descriptor)
        if isinstance(default, str) and bounds is not None and value not in bounds:
            raise NabiError(f"parameter {name}: {value!r} is not one of {tuple(bounds)}")
        values[name] = value
    return values


def _is_range(bounds) -> bool:
    return (isinstance(bounds, tuple) and len(bounds) == 2
            and all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in bounds))


def user_arguments(argv) -> list[str]:
    """The arguments of a node's command line (argv[1:]) that are not ROS arguments: each
    `--ros-args ...` up to a `--` or the end is left out (`ros2 run` puts the user's arguments
    first and may add its own `--ros-args` after them)."""
    out, in_ros_args = [], False
    for arg in list(argv)[1:]:
        if in_ros_args:
            in_ros_args = arg != "--"
        elif arg == "--ros-args":
            in_ros_args = True
        else:
            out.append(arg)
    return out


def help_requested(argv=None) -> bool:
    """Whether the command line (default sys.argv) asks for -h or --help outside its ROS
    arguments."""
    return any(arg in HELP_OPTIONS for arg in user_arguments(sys.argv if argv is None else argv))


def type_name(entry) -> str:
    """The ROS parameter type a table entry (or a bare default) declares (the names `ros2
    param describe` uses)."""
    s = entry if isinstance(entry, Spec) else Spec(entry, "")
    if s.type:
        return s.type
    if isinstance(s.default, list):
        numbers = s.default and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                    for v in s.default)
        return "double array" if numbers else "string array"
    for python_type, name in _TYPE_NAMES:
        if isinstance(s.default, python_type):
            return name
    raise TypeError(f"no ROS parameter type for a default of {type(s.default).__name__}")


def _shown(value) -> str:
    """A value as it is written on the command line or in a parameter YAML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    return str(value)


def parameters_text(table: dict, width: int = 100) -> str:
    """Each parameter of `table` with its type, default, range or choices, whether it can be
    set while the node runs, and description; then the names of rclpy's own."""
    lines = ["parameters (-p NAME:=VALUE, or a --params-file YAML under ros__parameters; "
             "'tunable' ones also with ros2 param set while the node runs, the rest read-only):"
             if table else "parameters: none of its own"]
    for name, entry in table.items():
        s = spec(entry)
        head = f"  {name}  {type_name(s)}, default {_shown(s.default)}"
        if _is_range(s.bounds):
            head += f", range [{_shown(s.bounds[0])}, {_shown(s.bounds[1])}]"
        elif s.bounds is not None:
            head += f", one of {', '.join(_shown(b) for b in s.bounds)}"
        if s.tunable:
            head += ", tunable"
        lines += textwrap.wrap(head, width, subsequent_indent=" " * 6)
        lines += textwrap.wrap(" ".join(s.description.split()), width, initial_indent=" " * 6,
                               subsequent_indent=" " * 6)
    lines.append(f"rclpy's own: {', '.join(RCLPY_PARAMETERS)}")
    return "\n".join(lines)


def parameters_help(prog: str, summary: str, table: dict, width: int = 100) -> str:
    """The `--help` text of a node: usage, `summary`, then parameters_text(table)."""
    lines = [f"usage: {prog} [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] ...]", ""]
    if summary:
        lines += textwrap.wrap(" ".join(summary.split()), width) + [""]
    return "\n".join(lines + [parameters_text(table, width)])


def print_help_if_asked(prog: str, node_class, argv=None) -> bool:
    """Print the --help of `node_class` (its module docstring's first paragraph and its PARAMS)
    when the command line asks for it; returns whether it did. Call before rclpy.init."""
    if not help_requested(argv):
        return False
    doc = sys.modules[node_class.__module__].__doc__ or ""
    print(parameters_help(prog, doc.split("\n\n")[0], getattr(node_class, "PARAMS", {})))
    return True


IGNORED_OVERRIDE_PREFIXES = ("qos_overrides.",)
"""Parameter names rclpy itself may be given without the node declaring them."""


def undeclared_overrides(node) -> list[str]:
    """The parameters given to ``node`` (a params file, ``-p name:=value``) that it never
    declared, sorted. rclpy ignores them silently, so a misspelt key (``clock_mdoe``) would run
    the node on the default of the key it meant. rclpy keeps the overrides in
    ``Node._parameter_overrides`` (Foxy to Jazzy); without it nothing can be checked: []."""
    overrides = getattr(node, "_parameter_overrides", None) or {}
    return sorted(name for name in overrides
                  if not name.startswith(IGNORED_OVERRIDE_PREFIXES) and not node.has_parameter(name))


def reject_undeclared_overrides(node) -> None:
    """Raise ConfigError naming every parameter given to the node that it does not have, with
    the names it does have (call once the node has declared all of its parameters)."""
    import difflib
    unknown = undeclared_overrides(node)
    if unknown:
        known = sorted(node.list_parameters([], 0).names)
        if len(known) <= 20:
            said = f"its parameters are {', '.join(known)}"
        else:  # (the gait controller has over 200: the nearest names, and where the rest are)
            near = sorted({m for name in unknown for m in difflib.get_close_matches(name, known, 3, 0.6)})
            said = (f"{'did you mean ' + ' or '.join(near) + '? ' if near else ''}its {len(known)} "
                    f"parameters: --help")
        raise ConfigError(", ".join(unknown),
                          f"not a parameter of {node.get_name()} (a misspelt key would leave the "
                          f"node on its default); {said}")


def reject_undocumented_parameters(node, table: dict) -> None:
    """Raise NabiError naming each parameter `node` declared that is neither in its declaration
    table nor rclpy's own: --help would not show it (a declaration outside the table)."""
    extra = sorted(name for name in set(node.list_parameters([], 0).names) - set(table)
                   if name not in RCLPY_PARAMETERS and not name.startswith(IGNORED_OVERRIDE_PREFIXES))
    if extra:
        raise NabiError(f"{node.get_name()} declares {', '.join(extra)} outside its PARAMS table "
                        "(its --help would not show them): declare them in the table")


def check_parameters(node, table: dict) -> None:
    """Once `node` has declared its parameters from `table`: raise naming each parameter it was
    given but does not declare (reject_undeclared_overrides: a misspelt key in its YAML
    or on its command line, ConfigError), then each it declares outside the table
    (reject_undocumented_parameters); the node's main prints the one line and exits 2."""
    reject_undeclared_overrides(node)
    reject_undocumented_parameters(node, table)


def config_parameters(config, prefix: str = "", exclude: tuple = ()) -> dict:
    """The parameter table entries (Spec) of a configuration dataclass tree
    (nabi_model.config_schema.declarations), named `prefix` + the dotted name, but for the
    names in `exclude` (a field the node sets itself): the unit in brackets after the
    description, the range (an open low end, an array's per-element range said in the
    description), the choices of a string, and whether it is tunable."""
    from nabi_model.config_schema import declarations
    table = {}
    for d in declarations(config):
        if d.name in exclude:
            continue
        p = d.param
        text = p.description + (f" [{p.unit}]" if p.unit else "")
        bounds = None
        if p.range is not None and d.kind in ("double", "integer"):
            cast = float if d.kind == "double" else int
            bounds = (cast(p.range[0]), cast(p.range[1]))
            if isinstance(p.none, (int, float)) and not bounds[0] <= p.none <= bounds[1]:
                text += f"; {p.none:g} or in [{p.range[0]:g}, {p.range[1]:g}]"
                bounds = (cast(min(p.none, bounds[0])), cast(max(p.none, bounds[1])))
            elif p.lo_open:
                text += f"; above {p.range[0]:g}"
        elif p.range is not None:
            text += f"; each in {'(' if p.lo_open else '['}{p.range[0]:g}, {p.range[1]:g}]"
        if d.kind == "string":
            bounds = p.choices
        elif d.kind == "names":
            text += f" (of {', '.join(p.choices)})"
        table[prefix + d.name] = Spec(d.value, text, bounds, p.tunable,
                                      "double array" if d.kind == "double array" else "")
    return table


def config_from_parameters(config, values: dict, prefix: str = ""):
    """`config` with every parameter of `values` ({name: value} as declare_parameters returns
    them) named `prefix` + one of its dotted names, validated (nabi_model.config_schema:
    type, range, choices, then the dataclasses' own checks); a value that does not fit raises
    NabiError naming the parameter (run_node: one line, exit 2)."""
    from nabi_model.config_schema import apply_values, declarations
    names = {prefix + d.name for d in declarations(config)}
    try:
        return apply_values(config, {name[len(prefix):]: value for name, value in values.items()
                                     if name in names})
    except ConfigError as exc:
        raise NabiError(f"parameter {prefix}{exc}") from None


class ConfigTuning:
    """The tunable parameters of a configuration object, set while the node runs.

    A set of any of its parameters (`ros2 param set`, the SetParameters service) reaches the
    set-parameters callback after rclpy's own checks (read-only, type, the descriptor's range:
    refused with rclpy's reason); the callback builds the new configuration object from the one
    in effect (or the one already waiting) through config_schema.apply_values, refusing a value
    that does not fit with the ConfigError's line as the reason, and stores it. The node's loop
    takes it between two ticks (`apply`, or `take`): the loop's tick never sees a half-updated
    configuration, and the callback does no more than store (the lock guards that one
    reference, never held in a tick). `changes` (parameters changed since the start) and
    `last_change` (the last set's, "name before -> after; ...") are for the node's diagnostics.
    """

    def __init__(self, node, config, prefix: str = ""):
        import threading
        self.config = config
        self._prefix = prefix
        self._names = set(config_parameters(config, prefix))
        self._pending = None
        self.previous = config
        self._lock = threading.Lock()
        self.changes = 0
        self.last_change = ""
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, parameters):
        from rcl_interfaces.msg import SetParametersResult

        from nabi_model.config_schema import apply_values
        n = len(self._prefix)
        mine = {p.name[n:]: p.value for p in parameters if p.name in self._names}
        if not mine:
            return SetParametersResult(successful=True)
        with self._lock:
            base = self._pending if self._pending is not None else self.config
            try:
                new = apply_values(base, mine)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=f"{self._prefix}{exc}")
            self._pending = new
        return SetParametersResult(successful=True)

    def waiting(self) -> bool:
        """Whether a set is waiting for `take`."""
        return self._pending is not None

    def take(self):
        """None, or (the configuration the parameters set since the last call make, [(name,
        before, after)] of what changed); the new one is then the one in effect."""
        if self._pending is None:
            return None
        with self._lock:
            new, self._pending = self._pending, None
        from nabi_model.config_schema import changed
        changes = [(self._prefix + name, before, after) for name, before, after in changed(self.config, new)]
        self.previous, self.config = self.config, new  # (apply: previous again if refused)
        return new, changes

    def apply(self, reconfigure, logger, step: str = "tick") -> bool:
        """take(), and the new configuration handed to `reconfigure` (the core's, which may
        refuse it with a NabiError: then the one in effect stays, and the log says why); the
        change is logged as in effect from the next `step`. Returns whether anything changed."""
        taken = self.take()
        if taken is None or not taken[1]:
            return False
        try:
            reconfigure(taken[0])
        except NabiError as exc:  # (rclpy refused a set of a read-only one before this)
            self.config = self.previous
            logger.error(f"parameters not applied: {exc}")
            return False
        self.changes += len(taken[1])
        self.last_change = "; ".join(f"{name} {_shown(before)} -> {_shown(after)}"
                                     for name, before, after in taken[1])
        logger.info(f"parameters set, in effect from the next {step}: {self.last_change}")
        return True
