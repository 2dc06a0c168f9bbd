"""A node's parameters from one declaration table, and the `--help` that prints that table.

Every NABi-2 node lists its parameters once, in a class attribute::

    PARAMS = {name: (default, description, bounds), ...}

bounds: (low, high) for a number (the descriptor's range: rclpy refuses a value outside it), the
choices of a string (checked after the declaration: NabiError naming the parameter), or None. A
list default is a string array (declared by type: an empty list names no type). The node
declares the whole table with `declare_parameters` (read-only, described); `--help` prints the
same table before rclpy.init, without building the node or starting anything, so what it shows
is what the node declares; `reject_undocumented_parameters` stops a node (run_node, at start)
that declares a parameter its table lacks, so the two cannot drift apart.
"""
from __future__ import annotations

import sys
import textwrap

HELP_OPTIONS = ("-h", "--help")

RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")
"""The parameters rclpy declares on every node itself (Jazzy)."""

_TYPE_NAMES = ((bool, "boolean"), (int, "integer"), (float, "double"), (str, "string"),
               (list, "string array"))


def declare_parameters(node, table: dict) -> dict:
    """Declare every parameter of `table` on `node` (read-only, with its description and range)
    and return {name: value}. A string outside its choices, a wrong type or a value out of range
    raises NabiError naming the parameter (run_node: one line, exit 2)."""
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    ParameterType)
    from rclpy.parameter import Parameter

    from nabi_model.errors import NabiError
    from nabi_ros import declare_parameter
    values = {}
    for name, (default, description, bounds) in table.items():
        descriptor = ParameterDescriptor(description=description, read_only=True)
        if isinstance(default, list):
            descriptor.type = ParameterType.PARAMETER_STRING_ARRAY
            value = declare_parameter(node, name, Parameter.Type.STRING_ARRAY, descriptor)
            values[name] = [str(v) for v in (value or []) if str(v)]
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


def type_name(default) -> str:
    """The ROS parameter type a table default declares (the names `ros2 param describe` uses)."""
    for python_type, name in _TYPE_NAMES:
        if isinstance(default, python_type):
            return name
    raise TypeError(f"no ROS parameter type for a default of {type(default).__name__}")


def _shown(value) -> str:
    """A value as it is written on the command line or in a parameter YAML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    return str(value)


def parameters_text(table: dict, width: int = 100) -> str:
    """Each parameter of `table` with its type, default, range or choices and description, then
    the names of rclpy's own."""
    lines = ["parameters (read-only; -p NAME:=VALUE, or a --params-file YAML under "
             "ros__parameters):" if table else "parameters: none of its own"]
    for name, (default, description, bounds) in table.items():
        head = f"  {name}  {type_name(default)}, default {_shown(default)}"
        if _is_range(bounds):
            head += f", range [{_shown(bounds[0])}, {_shown(bounds[1])}]"
        elif bounds is not None:
            head += f", one of {', '.join(_shown(b) for b in bounds)}"
        lines += textwrap.wrap(head, width, subsequent_indent=" " * 6)
        lines += textwrap.wrap(" ".join(description.split()), width, initial_indent=" " * 6,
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


def reject_undocumented_parameters(node, table: dict) -> None:
    """Raise NabiError naming each parameter `node` declared that is neither in its declaration
    table nor rclpy's own: --help would not show it (a declaration outside the table)."""
    from nabi_model.errors import NabiError
    from nabi_ros import IGNORED_OVERRIDE_PREFIXES
    extra = sorted(name for name in set(node.list_parameters([], 0).names) - set(table)
                   if name not in RCLPY_PARAMETERS and not name.startswith(IGNORED_OVERRIDE_PREFIXES))
    if extra:
        raise NabiError(f"{node.get_name()} declares {', '.join(extra)} outside its PARAMS table "
                        "(its --help would not show them): declare them in the table")
