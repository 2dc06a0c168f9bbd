"""The gait configuration as parameters (nabi_model.config_schema): every field of every gait's
dataclass is a described parameter with a dotted name; the schema's ranges are the dataclasses'
own checks; values go to the configuration and back unchanged, and a value that does not fit is
refused naming the parameter; the controller takes a new configuration between ticks, the
tunable fields only."""
import dataclasses

import pytest

from nabi_model.config_schema import apply_values, changed, declarations, range_disagreements
from nabi_model.errors import ConfigError

from nabi_control.core.config import GaitControllerConfig

from closed_loop import ClosedLoop  # noqa: E402

# bounds that depend on another field (the dataclass checks the pair)
CROSS_FIELD = ("balance.recovery_swing_delay_s", "walk_dual_impedance.delta_l_m",
               "walk_dual_impedance.swing_timeout_s")


def test_every_field_is_a_described_parameter_with_a_dotted_name():
    decls = declarations(GaitControllerConfig())
    names = [d.name for d in decls]
    assert len(names) == len(set(names)) > 200
    assert "pronk.thrust_extension_m" in names and "walk.kp_swing_s2" in names
    for d in decls:
        assert d.param.description.strip(), d.name
        if d.kind in ("double", "integer", "double array") and d.name.endswith(("_m", "_s", "_rad")):
            assert d.param.unit, f"{d.name}: no unit"
    tunable = {d.name for d in decls if d.param.tunable}
    assert "pronk.kp_pitch_n_per_rad" in tunable and "walk.step_height_m" in tunable
    # what sizes, selects or is built once is read-only
    assert not tunable & {"pronk.nominal_stance", "balance.stance", "robot.peak_torque_nm",
                          "turning_gaits", "balance.roll_controller", "walk_zmp.preview_dt_s",
                          "control_period_s"}


def test_the_schema_ranges_are_the_dataclasses_own_checks():
    assert range_disagreements(GaitControllerConfig(), CROSS_FIELD) == []


@pytest.mark.parametrize("schema_range, words", [
    ((0.01, 1.5), "fall.max_roll_rad: 0.01, inside the schema's [0.01, 1.5], is refused"),
    ((0.05, 1.0), "fall.max_roll_rad: 1.000001 passes the dataclass, outside the schema's [0.05, 1]"),
])
def test_a_disagreement_is_found(schema_range, words):
    """The check itself can fail: a schema range wider or narrower than the dataclass's check."""
    from nabi_control.core.config import FallConfig
    field = next(f for f in dataclasses.fields(FallConfig) if f.name == "max_roll_rad")
    original = field.metadata
    field.metadata = {"nabi_param": dataclasses.replace(original["nabi_param"], range=schema_range)}
    try:
        found = range_disagreements(GaitControllerConfig(), CROSS_FIELD)
    finally:
        field.metadata = original
    assert [line for line in found if line.startswith(words)], found


def test_values_go_to_the_configuration_and_back():
    default = GaitControllerConfig()
    values = {d.name: d.value for d in declarations(default)}
    assert apply_values(default, values) == default
    new = apply_values(default, {"pronk.thrust_extension_m": 0.12, "walk.kp_swing_s2": [300.0, 0.0, 300.0],
                                 "pronk.nominal_stance": [0.0, 0.0], "robot.mass_kg": 11.0,
                                 "turning_gaits": "walk,pronk", "jump_transition_hops": 6})
    assert new.pronk.thrust_extension_m == 0.12 and new.walk.kp_swing_s2 == (300.0, 0.0, 300.0)
    assert new.pronk.nominal_stance is None and new.robot.mass_kg == 11.0
    assert new.turning_gaits == ("walk", "pronk") and new.jump_transition_hops == 6
    assert new.jump == default.jump  # the other gait's HopConfig untouched
    assert {name for name, _, _ in changed(default, new)} == {
        "pronk.thrust_extension_m", "walk.kp_swing_s2", "pronk.nominal_stance", "robot.mass_kg",
        "turning_gaits", "jump_transition_hops"}
    assert apply_values(default, {"robot.mass_kg": 0.0}).robot.mass_kg is None


@pytest.mark.parametrize("values, key, words", [
    ({"pronk.thrust_extension_m": 0.3}, "pronk.thrust_extension_m", "must be in [0, 0.25]"),
    ({"pronk.thrust_extension_m": "high"}, "pronk.thrust_extension_m", "must be a number"),
    ({"pronk.td_velocity_m_s": 0.0}, "pronk.td_velocity_m_s", "must be in (0, 10]"),
    ({"balance.roll_controller": 1}, "balance.roll_controller", "true or false"),
    ({"jump_transition_hops": 2.5}, "jump_transition_hops", "an integer"),
    ({"walk.kp_swing_s2": [1.0, 2.0]}, "walk.kp_swing_s2", "a list of 3 numbers"),
    ({"walk.kp_swing_s2": [1.0, -2.0, 3.0]}, "walk.kp_swing_s2[1]", "must be in [0, inf]"),
    ({"turning_gaits": "walk,moon"}, "turning_gaits", "'moon' is not one of"),
    ({"pronk.thrust_extension": 0.1}, "pronk.thrust_extension", "not a parameter"),
    ({"pronk": 0.1}, "pronk", "not a parameter"),
    # the dataclasses' own checks (a bound on a pair), under the parameter's name
    ({"walk_dual_impedance.l0_minus_m": 0.69}, "walk_dual_impedance.delta_l_m", "0.70 m reach"),
    ({"jump.nominal_stance": [0.9, -0.5]}, "jump.nominal_stance[0]", "must be in"),
])
def test_a_value_that_does_not_fit_is_refused_naming_the_parameter(values, key, words):
    with pytest.raises(ConfigError) as err:
        apply_values(GaitControllerConfig(), values)
    assert err.value.key == key and words in str(err.value), str(err.value)


def test_the_controller_takes_a_tunable_change_between_ticks_and_refuses_a_fixed_one():
    cl = ClosedLoop("stand", seed=0)
    cl.cmd_vel = (0.4, 0.0)
    cl.run(0.02)
    counts = cl.ctrl.cmd_vel_counts
    assert counts.clamped_linear_x == 0
    config = apply_values(cl.ctrl.config, {"max_forward_speed_m_s": 0.3})
    cl.ctrl.reconfigure(config)
    assert cl.ctrl.ctx.config is config and cl.ctrl.robot.config is config.robot
    cl.run(0.02)
    assert counts.clamped_linear_x > 0 and cl.ctrl.state().cmd_vel[0] == pytest.approx(0.3)
    with pytest.raises(ConfigError, match="pronk.nominal_stance: is read-only"):
        cl.ctrl.reconfigure(apply_values(config, {"pronk.nominal_stance": [0.3, -0.6]}))
    assert cl.ctrl.config is config
