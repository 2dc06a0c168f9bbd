"""The hardware YAML: the shipped file is valid and agrees with the robot model; every bad value
raises ConfigError naming its key."""
import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from nabi_model.errors import ConfigError
from nabi_model.names import JOINT_NAMES, LEG_NAMES

from nabi_hw.config import default_config_path, load_hardware_config, parse_hardware_config

SHIPPED = Path(__file__).resolve().parents[1] / "config" / "hardware.yaml"


@pytest.fixture(scope="module")
def shipped():
    return yaml.safe_load(SHIPPED.read_text())


def test_shipped_config_is_valid_and_found_by_default():
    assert default_config_path() == SHIPPED
    hw = load_hardware_config()
    assert tuple(hw.chains) == LEG_NAMES
    assert tuple(j for c in hw.chains.values() for j in c.joint_names) == JOINT_NAMES
    assert hw.joint_states.merged_by in LEG_NAMES
    assert set(hw.ports()) == {"BEAR front chain", "BEAR back chain", "VN-100 IMU"}
    assert hw.chains["back"].command_timeout_s == hw.chains["front"].command_timeout_s  # shared


def test_position_limits_lie_within_the_robot_model():
    """The model file is the single source of truth for joint ranges (STYLE.md rule 7)."""
    from nabi_model.model import load_mujoco
    import mujoco

    model = load_mujoco(check=False)
    hw = load_hardware_config()
    for chain in hw.chains.values():
        for j in chain.joints:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j.name)
            assert jid >= 0, j.name
            if model.jnt_limited[jid]:
                lo, hi = model.jnt_range[jid]
                assert lo - 1e-9 <= j.position_min_rad < j.position_max_rad <= hi + 1e-9, j.name
            else:
                assert not math.isfinite(j.position_min_rad) or j.position_min_rad < 0


def test_chain_override_wins_and_is_named(shipped):
    d = copy.deepcopy(shipped)
    d["chains"]["back"]["command_timeout_s"] = 0.2
    hw = parse_hardware_config(d)
    assert hw.chains["back"].command_timeout_s == 0.2
    assert hw.chains["front"].command_timeout_s == shipped["bear"]["command_timeout_s"]
    d["chains"]["back"]["command_timeout_s"] = -1
    with pytest.raises(ConfigError) as e:
        parse_hardware_config(d)
    assert e.value.key == "chains.back.command_timeout_s"


def _set(d, dotted, value):
    *path, last = dotted.split(".")
    for k in path:
        d = d[k]
    if value is _DELETE:
        del d[last]
    else:
        d[last] = value


_DELETE = object()


@pytest.mark.parametrize("key, value, match", [
    ("chains.front.ids", [1, 2], "must list 3 actuator IDs"),
    ("chains.front.ids", [1, 1, 2], "must differ"),
    ("chains.back.ids", [1, 2, 300], "integers"),
    ("chains.back.polarity", [1, 0, 1], "1 or -1"),
    ("chains.front.offsets_rad", [0.0, float("nan"), 0.0], "finite"),
    ("chains.front.port", "", "non-empty"),
    ("chains.front.port", _DELETE, "missing"),
    ("chains.front.prot", "/dev/x", "unknown key"),
    ("chains.middle", {}, "unknown key"),
    ("bear.max_current_a", 150.0, "outside"),
    ("bear.max_torque_nm", "lots", "finite number"),
    ("bear.retries", 1.5, "integer"),
    ("bear.position_limits_rad.knee", [1.0, -1.0], "min must be below max"),
    ("bear.position_limits_rad.ankle", [0.0, 1.0], "unknown key"),
    ("bear.status_registers", ["input_voltage"], "torque_enable"),
    ("bear.status_registers", ["torque_enable", "flux_capacitor"], "not a BEAR status"),
    ("joint_states.merged_by", "left", "not one of"),
    ("imu.rate_hz", 200.0, "400 or 800"),
    ("imu.baudrate", 250000, "not a VN-100 rate"),
    ("imu.orientation_stddev_rad", [0.01, 0.01], "must list 3"),
])
def test_bad_values_name_their_key(shipped, key, value, match):
    d = copy.deepcopy(shipped)
    _set(d, key, value)
    with pytest.raises(ConfigError, match=match) as e:
        parse_hardware_config(d)
    assert e.value.key == key
    assert str(e.value).startswith(key)


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read") as e:
        load_hardware_config(tmp_path / "absent.yaml")
    assert e.value.key == "config_file"
    bad = tmp_path / "bad.yaml"
    bad.write_text("bear: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_hardware_config(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_hardware_config(bad)


def test_limits_reach_make_safe_in_joint_order():
    from nabi_hw.bear_backend import safety_limits

    hw = load_hardware_config()
    limits = safety_limits(hw.chains["front"])
    np.testing.assert_array_equal(limits.position_min_rad, [-0.5, -3.05, -np.inf])
    assert limits.command_timeout_s == hw.chains["front"].command_timeout_s
