"""nabi_ros.parameters: one declaration table per node, declared as such (read-only, ranges,
choices, string arrays), printed by --help, and held to: a node that declares a parameter outside
its table is stopped (its --help would not show it)."""
import pytest
from nabi_testing import require

rclpy = require("rclpy")
from rclpy.node import Node  # noqa: E402

from nabi_model.errors import NabiError  # noqa: E402
from nabi_ros.parameters import (declare_parameters, help_requested, parameters_help,  # noqa: E402
                                 reject_undocumented_parameters, user_arguments)

TABLE = {
    "rate_hz": (50.0, "how often [Hz]", (1.0, 100.0)),
    "count": (3, "how many", (0, 10)),
    "mode": ("fast", "fast or slow", ("fast", "slow")),
    "enabled": (True, "on or off", None),
    "topics": ([], "topics to read", None),
}


@pytest.fixture()
def context():
    context = rclpy.Context()
    yield context
    rclpy.try_shutdown(context=context)


def node_with(context, *overrides: str) -> Node:
    args = ["--ros-args", *[a for o in overrides for a in ("-p", o)]] if overrides else None
    rclpy.init(args=args, context=context)
    return Node("table_test", context=context)


def test_the_table_is_declared_with_its_defaults_read_only_and_described(context):
    node = node_with(context)
    values = declare_parameters(node, TABLE)
    assert values == {"rate_hz": 50.0, "count": 3, "mode": "fast", "enabled": True, "topics": []}
    described = node.describe_parameter("rate_hz")
    assert described.read_only and described.description == "how often [Hz]"
    assert described.floating_point_range[0].to_value == 100.0
    assert node.describe_parameter("count").integer_range[0].from_value == 0
    reject_undocumented_parameters(node, TABLE)  # nothing outside the table
    node.destroy_node()


def test_given_values_and_refusals_name_the_parameter(context):
    node = node_with(context, "rate_hz:=20.0", "topics:=[a, b]", "mode:=slow")
    values = declare_parameters(node, TABLE)
    assert (values["rate_hz"], values["topics"], values["mode"]) == (20.0, ["a", "b"], "slow")
    node.destroy_node()
    for bad, words in (("rate_hz:=500.0", "parameter rate_hz"), ("mode:=medium", "'medium' is not one of"),
                       ("count:=1.5", "parameter count")):
        other = rclpy.Context()
        rclpy.init(args=["--ros-args", "-p", bad], context=other)
        node = Node("table_test", context=other)
        with pytest.raises(NabiError, match=words):
            declare_parameters(node, TABLE)
        node.destroy_node()
        rclpy.shutdown(context=other)


def test_a_parameter_declared_outside_the_table_stops_the_node(context):
    node = node_with(context)
    declare_parameters(node, TABLE)
    node.declare_parameter("secret_gain", 1.0)
    with pytest.raises(NabiError, match="secret_gain outside its PARAMS table"):
        reject_undocumented_parameters(node, TABLE)
    node.destroy_node()


@pytest.mark.parametrize("argv, user, asked", [
    (["node", "--help"], ["--help"], True),
    (["node", "-h", "--ros-args", "-p", "a:=1"], ["-h"], True),  # ros2 run appends --ros-args
    (["node", "--ros-args", "-p", "a:=1", "--", "-h"], ["-h"], True),
    (["node", "--ros-args", "-r", "__node:=h", "-h"], [], False),  # inside the ROS arguments
    (["node", "--ros-args", "-p", "help:=1"], [], False),
    (["node"], [], False),
])
def test_help_is_found_among_the_user_arguments_only(argv, user, asked):
    assert user_arguments(argv) == user
    assert help_requested(argv) is asked


def test_the_help_lists_each_parameter_with_type_default_range_or_choices():
    text = parameters_help("table_node", "table_node: what it does.", TABLE)
    lines = text.splitlines()
    assert lines[0].startswith("usage: table_node [-h]") and "table_node: what it does." in lines
    assert "  rate_hz  double, default 50.0, range [1.0, 100.0]" in lines
    assert "  count  integer, default 3, range [0, 10]" in lines
    assert "  mode  string, default 'fast', one of 'fast', 'slow'" in lines
    assert "  enabled  boolean, default true" in lines
    assert "  topics  string array, default []" in lines
    assert lines[lines.index("  rate_hz  double, default 50.0, range [1.0, 100.0]") + 1].strip() == "how often [Hz]"
    assert lines[-1] == "rclpy's own: use_sim_time, start_type_description_service"
