"""nabi_ros.parameters with a configuration dataclass (nabi_model.config_schema): its fields
declared as parameters (dotted names, tunable ones writable, the rest read-only, units and
ranges in the descriptors), built into the configuration once, and `ConfigTuning`: a set is
validated into a new configuration in the set-parameters callback, two sets before the loop
takes them make one configuration, and a configuration the core refuses leaves the one in
effect."""
from dataclasses import dataclass, field

import pytest
from nabi_testing import require

rclpy = require("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from nabi_model.config_schema import param  # noqa: E402
from nabi_model.errors import ConfigError, NabiError  # noqa: E402
from nabi_ros.parameters import (ConfigTuning, config_from_parameters, config_parameters,  # noqa: E402
                                 declare_parameters)


@dataclass(frozen=True)
class Leg:
    kp_n_per_m: tuple = param((100.0, 200.0), "stiffness x, z", "N/m", (0.0, 1000.0), tunable=True)
    reach_m: float = param(0.6, "longest reach", "m", (0.3, 0.7), tunable=True)


@dataclass(frozen=True)
class Toy:
    rate_hz: float = param(100.0, "how often", "Hz", (1.0, 1000.0))
    mode: str = param("soft", "soft or hard", choices=("soft", "hard"))
    leg: Leg = field(default_factory=Leg)

    def __post_init__(self):
        if self.leg.reach_m > 0.65 and self.mode == "hard":
            raise ConfigError("leg.reach_m", "at most 0.65 in hard mode")


class Logger:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(("info", text))

    def error(self, text):
        self.lines.append(("error", text))


@pytest.fixture()
def node():
    context = rclpy.Context()
    rclpy.init(args=["--ros-args", "-p", "leg.reach_m:=0.5"], context=context)
    node = Node("toy", context=context)
    yield node
    node.destroy_node()
    rclpy.shutdown(context=context)


def test_a_configuration_is_declared_built_and_tuned(node):
    table = config_parameters(Toy())
    assert table["leg.kp_n_per_m"].description == "stiffness x, z [N/m]; each in [0, 1000]"
    values = declare_parameters(node, table)
    config = config_from_parameters(Toy(), values)
    assert config == Toy(leg=Leg(reach_m=0.5))
    assert node.describe_parameter("rate_hz").read_only
    assert not node.describe_parameter("leg.reach_m").read_only
    tuning = ConfigTuning(node, config)
    assert not tuning.waiting()

    def results(*params):
        return [(r.successful, r.reason) for r in node.set_parameters(list(params))]
    assert results(Parameter("rate_hz", value=50.0)) == [
        (False, "Trying to set a read-only parameter: rate_hz.")]
    assert results(Parameter("leg.kp_n_per_m", value=[100.0, -1.0]))[0] == (
        False, "leg.kp_n_per_m[1]: must be in [0, 1000], got -1.0")
    assert results(Parameter("leg.reach_m", value=0.62)) == [(True, "")]
    assert results(Parameter("leg.kp_n_per_m", value=[150.0, 250.0])) == [(True, "")]
    assert tuning.waiting() and tuning.config is config  # nothing in effect before the loop takes it
    logger = Logger()
    taken = []
    assert tuning.apply(taken.append, logger)
    assert taken == [Toy(leg=Leg((150.0, 250.0), 0.62))] and tuning.config is taken[0]
    assert tuning.changes == 2 and logger.lines == [
        ("info", "parameters set, in effect from the next tick: leg.kp_n_per_m [100.0, 200.0] -> "
                 "[150.0, 250.0]; leg.reach_m 0.5 -> 0.62")]
    assert not tuning.apply(taken.append, logger)  # nothing waiting


def test_a_configuration_the_core_refuses_leaves_the_one_in_effect(node):
    values = declare_parameters(node, config_parameters(Toy()))
    tuning = ConfigTuning(node, config_from_parameters(Toy(), values))
    before = tuning.config
    assert node.set_parameters([Parameter("leg.reach_m", value=0.6)])[0].successful

    def refuse(config):
        raise NabiError("leg.reach_m: not now")
    logger = Logger()
    assert not tuning.apply(refuse, logger)
    assert tuning.config is before and tuning.changes == 0
    assert logger.lines == [("error", "parameters not applied: leg.reach_m: not now")]


def test_a_value_out_of_place_stops_the_start_naming_it(node):
    values = declare_parameters(node, config_parameters(Toy()))
    values["mode"] = "hard"
    values["leg.reach_m"] = 0.7
    with pytest.raises(NabiError, match="parameter leg.reach_m: at most 0.65 in hard mode"):
        config_from_parameters(Toy(), values)
