"""The filters' configuration as parameters (nabi_model.config_schema): EkfConfig's fields are
described parameters whose schema is the dataclass's own check; a filter reconfigured (the
estimator node's `ros2 param set`, between two steps) steps exactly as one built with that
configuration -- every figure its steps keep precomputed is refreshed -- and refuses a change to
what is built into it."""
import dataclasses

import numpy as np
import pytest

from nabi_model.config_schema import apply_values, declarations, range_disagreements
from nabi_model.errors import ConfigError

from nabi_estimation.core.ekf import EkfConfig, LegImuEkf, noise_model
from nabi_estimation.core.invariant_ekf import InvariantEkf

from synthetic import make_run, sway


def test_every_field_is_a_described_parameter_and_its_schema_is_the_check():
    decls = declarations(EkfConfig())
    assert len(decls) == len(dataclasses.fields(EkfConfig))
    assert all(d.param.description for d in decls)
    assert {d.name for d in decls if not d.param.tunable} == {
        "gravity_m_s2", "foot_radius_m", "joseph_form", "flat_ground"}
    assert range_disagreements(EkfConfig()) == []
    assert range_disagreements(noise_model("simulator")) == []


@pytest.mark.parametrize("cls", [LegImuEkf, InvariantEkf])
def test_a_filter_reconfigured_between_steps_steps_as_one_built_so(kinematics, q_stand, cls):
    run = make_run(kinematics, q_stand, duration_s=0.5, seed=5, trajectory=sway([0.02, 0.01, 0.02], 1.0),
                   gyro_noise_std=1.2e-3, accel_noise_std=0.028)
    start = EkfConfig(foot_radius_m=0.0)
    # every noise figure and gate changed at once (the steps' cached squares among them)
    changed = apply_values(start, {"accel_noise_density_m_s2_rthz": 5e-3, "gyro_noise_density_rad_s_rthz": 3e-4,
                                   "foot_stance_noise_density_m_rts": 4e-3, "kinematics_noise_std_m": 4e-3,
                                   "encoder_noise_std_rad": 2e-3, "ground_height_noise_std_m": 1e-2,
                                   "foot_accel_noise_gain": 1e-3, "kinematics_accel_noise_gain": 1e-3,
                                   "accel_bias_random_walk_m_s3_rthz": 2e-3, "nis_gate": 50.0})
    filters = [cls(kinematics, start), cls(kinematics, changed)]
    filters[0].reconfigure(changed)  # built on `start`, then initialised and stepped on `changed`
    for f in filters:
        f.initialize(run.t_s[0], run.q_rad[0], run.contact[0], run.orientation_xyzw[0], position_m=run.r_m[0])
    for k in range(1, len(run.t_s)):
        for f in filters:
            f.step(run.t_s[k], run.gyro_rad_s[k], run.accel_m_s2[k], run.q_rad[k], run.contact[k])
    a, b = (f.estimate() for f in filters)
    assert np.array_equal(a.position_odom_m, b.position_odom_m)
    assert np.array_equal(a.linear_velocity_odom_m_s, b.linear_velocity_odom_m_s)
    assert np.array_equal(filters[0]._P, filters[1]._P)
    with pytest.raises(ConfigError, match="flat_ground: is read-only"):
        filters[0].reconfigure(dataclasses.replace(changed, flat_ground=False))
    assert filters[0].config is changed
