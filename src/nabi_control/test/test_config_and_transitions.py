"""Configuration validation (ConfigError names the key) and the gait transition rules."""
import dataclasses

import numpy as np
import pytest

from nabi_model.errors import ConfigError

from nabi_control.core.config import (BalanceConfig, GaitControllerConfig, HopConfig,
                                      RaibertConfig)
from nabi_control.core.gait_controller import GaitController, shortest_path


def test_defaults_are_valid_and_nested_keys_are_named():
    cfg = GaitControllerConfig()
    assert cfg.pronk.nominal_stance is not None and cfg.jump.nominal_stance is None
    with pytest.raises(ConfigError) as err:
        GaitControllerConfig.from_dict({"pronk": {"thrust_extension_m": 0.9}})
    assert err.value.key == "pronk.thrust_extension_m"
    with pytest.raises(ConfigError) as err:
        GaitControllerConfig.from_dict({"balance": {"kp_ee_n_per_m": [1.0, 2.0]}})
    assert err.value.key == "balance.kp_ee_n_per_m"
    with pytest.raises(ConfigError) as err:
        GaitControllerConfig.from_dict({"raibert": {"no_such_gain": 1.0}})
    assert err.value.key == "raibert.no_such_gain"
    with pytest.raises(ConfigError) as err:
        GaitControllerConfig(max_forward_speed_m_s=-1.0)
    assert err.value.key == "max_forward_speed_m_s"
    with pytest.raises(ConfigError) as err:
        BalanceConfig(roll_threshold_rad=0.6)
    assert err.value.key == "balance.roll_threshold_rad"
    with pytest.raises(ConfigError):
        HopConfig(nominal_stance=(0.2,))
    with pytest.raises(ConfigError):
        RaibertConfig(max_dx_flight_m=float("nan"))
    with pytest.raises(ValueError):  # ConfigError is a ValueError (STYLE.md 9)
        GaitControllerConfig(jump_transition_hops=0)


def test_from_dict_keeps_the_other_defaults():
    cfg = GaitControllerConfig.from_dict({"pronk": {"thrust_extension_m": 0.1},
                                          "balance": {"kp_ee_n_per_m": [500, 3000, 2000]}})
    default = GaitControllerConfig()
    assert cfg.pronk.thrust_extension_m == 0.1
    assert cfg.pronk.nominal_stance == default.pronk.nominal_stance
    assert cfg.balance.kp_ee_n_per_m == (500, 3000, 2000)
    assert cfg.jump == default.jump


def test_shortest_paths_follow_the_safe_transitions():
    assert shortest_path("stand", "jump") == ["pronk", "jump"]
    assert shortest_path("jump", "sit") == ["pronk", "stand", "sit"]
    assert shortest_path("passive", "stand") == ["stand"]
    assert shortest_path("sit", "pronk") == ["stand", "pronk"]
    assert shortest_path("stand", "stand") == []


@pytest.fixture(scope="module")
def controller():
    return GaitController()


def test_requests_from_passive(controller):
    assert controller.gait == "passive"
    ok, msg = controller.request_gait("pronk")
    assert not ok and "stand first" in msg
    ok, msg = controller.request_gait("jump")
    assert not ok and "stand first" in msg
    ok, msg = controller.request_gait("moonwalk")
    assert not ok and "unknown gait" in msg
    ok, msg = controller.request_gait("x" * 100_000)  # was echoed whole into the reply and log
    assert not ok and len(msg) < 200 and "100000 characters" in msg
    ok, msg = controller.request_gait("walk")
    assert not ok and "stand first" in msg
    ok, msg = controller.request_gait("passive")
    assert ok
    ok, msg = controller.request_gait("stand")
    assert ok and controller.state().target_gait == "stand"
    ok, msg = controller.request_gait("passive")  # always allowed, takes effect at once
    assert ok and controller.gait == "passive" and controller.state().target_gait == "passive"


def test_state_report_before_any_tick(controller):
    st = controller.state()
    assert st.gait == "passive" and st.phase == "damping" and not st.fault
    assert st.event_count == 0 and st.last_event == "" and np.isnan(st.last_event_stamp_s)


def test_cmd_vel_is_clamped_and_non_finite_measurements_fault():
    cfg = dataclasses.replace(GaitControllerConfig(), max_forward_speed_m_s=0.3,
                              max_backward_speed_m_s=0.2)
    ctrl = GaitController(cfg)
    from test_virtual_robot import measurements
    q = np.array([0.0, -0.49, 0.71, 0.0, 0.49, -0.71])
    cmd = ctrl.tick(measurements(q, stamp=0.0), None, None, (1.0, 0.5), 0.0)
    assert ctrl.state().cmd_vel == (0.3, 0.0)  # yaw rate limit is 0 by default
    ctrl.tick(measurements(q, stamp=0.001), None, None, (-1.0, 0.0), 0.001)
    assert ctrl.state().cmd_vel == (-0.2, 0.0)
    ctrl.tick(measurements(q, stamp=0.002), None, None, None, 0.002)
    assert ctrl.state().cmd_vel == (0.0, 0.0)
    bad = q.copy()
    bad[2] = np.nan
    cmd = ctrl.tick(measurements(bad, stamp=0.003), None, None, None, 0.003)
    assert ctrl.state().fault and "non-finite" in ctrl.state().fault_reason
    assert np.all(cmd.mode == 4)  # damping


def test_non_finite_and_clamped_cmd_vel_are_counted_per_axis():
    """A NaN or infinite cmd_vel axis is used as 0 and a value beyond the limits is clamped to
    them, as before, and now each is counted per axis (per tick, as the controller sees it)."""
    cfg = dataclasses.replace(GaitControllerConfig(), max_forward_speed_m_s=0.5,
                              max_yaw_rate_rad_s=0.3)
    ctrl = GaitController(cfg)
    from test_virtual_robot import measurements
    q = np.array([0.0, -0.49, 0.71, 0.0, 0.49, -0.71])
    ticks = iter(range(100))

    def tick(cmd_vel):
        t = next(ticks) * 0.001
        ctrl.tick(measurements(q, stamp=t), None, None, cmd_vel, t)
        return ctrl.cmd_vel_counts

    counts = tick((0.2, -0.1))  # within the limits: nothing to count
    assert (counts.nonfinite_linear_x, counts.nonfinite_angular_z, counts.clamped_linear_x,
            counts.clamped_angular_z, counts.last_given) == (0, 0, 0, 0, None)
    counts = tick((float("nan"), 0.0))
    assert ctrl.state().cmd_vel == (0.0, 0.0)
    assert (counts.nonfinite_linear_x, counts.nonfinite_angular_z) == (1, 0)
    assert counts.last_given[0] != counts.last_given[0]  # the NaN as given
    tick((1e9, 0.0))
    tick((1e9, 0.0))
    assert ctrl.state().cmd_vel[0] == 0.5
    assert (counts.clamped_linear_x, counts.clamped_angular_z, counts.last_given) == (2, 0, (1e9, 0.0))
    tick((0.0, float("-inf")))
    tick((-3.0, 2.0))  # both axes beyond: each counted
    assert (counts.nonfinite_linear_x, counts.nonfinite_angular_z) == (1, 1)
    assert (counts.clamped_linear_x, counts.clamped_angular_z) == (3, 1)
    tick(None)  # no command (stale): nothing given, nothing counted
    assert (counts.nonfinite_linear_x + counts.nonfinite_angular_z,
            counts.clamped_linear_x + counts.clamped_angular_z) == (2, 4)


def test_walking_gaits_build_their_models_before_they_are_entered(controller):
    """The OSC model and the ZMP preview gains (tens of ms) are built by `prepare` (called by
    request_gait, outside the control loop), once per controller, never in a tick."""
    from nabi_control.core.zmp_walk import preview_controller

    controller.prepare("walk")
    controller.prepare("walk_zmp")
    cache = controller.ctx.cache
    assert "osc" in cache
    preview = [v for k, v in cache.items() if isinstance(k, tuple) and k[0] == "zmp_preview"]
    assert len(preview) == 1 and preview_controller(controller.ctx) is preview[0]
    osc = cache["osc"]
    controller.prepare("walk")
    assert cache["osc"] is osc
