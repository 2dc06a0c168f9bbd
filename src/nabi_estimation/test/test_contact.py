"""Proprioceptive contact detection (contact.py): the force estimate of eq 3.1, the hysteresis,
the foot-speed and deviation evidence, the gait override, and the detector on the simulator."""
import math

import numpy as np
import pytest

from nabi_model.errors import ConfigError
from nabi_model.names import LEG_NAMES
from nabi_estimation.core.contact import ContactDetector, ContactDetectorConfig

DT = 0.0005   # 2 kHz, the hardware manager's rate


def torques_for(kinematics, q, forces_B):
    """Joint torques that hold ground reactions forces_B (2, 3) on massless legs: tau = -J^T f."""
    tau = np.zeros(6)
    for i, leg in enumerate(LEG_NAMES):
        tau[kinematics.leg_slice(leg)] = -kinematics.J_foot_B(q, leg).T @ forces_B[i]
    return tau


def feed(det, kinematics, q, normal_forces, t0=0.0, **kwargs):
    """Run the detector over a sequence of per-leg normal forces (n, 2); return states (n, 2)."""
    out = []
    for k, fn in enumerate(normal_forces):
        f = np.zeros((2, 3))
        f[:, 2] = fn
        est = det.update(t0 + k * DT, q, np.zeros(6), torques_for(kinematics, q, f), **kwargs)
        out.append(est.in_contact.copy())
    return np.array(out)


def test_force_estimate_inverts_the_massless_leg_model(kinematics, q_stand):
    det = ContactDetector(kinematics)
    f = np.array([[3.0, -1.0, 50.0], [-4.0, 2.0, 60.0]])
    est = det.foot_forces_B(q_stand, torques_for(kinematics, q_stand, f))
    np.testing.assert_allclose(est, f, rtol=1e-3, atol=0.05)
    # with a tilted body the normal force is the world-vertical part
    R = np.array([[np.cos(0.2), 0, np.sin(0.2)], [0, 1, 0], [-np.sin(0.2), 0, np.cos(0.2)]])
    out = det.update(0.0, q_stand, np.zeros(6), torques_for(kinematics, q_stand, f), R_WB=R)
    np.testing.assert_allclose(out.normal_force_n, f @ R[2], rtol=1e-3)


def test_the_closed_form_solve_is_the_damped_least_squares(kinematics, q_stand):
    """_forces' adjugate solve against numpy's -(J J^T + lambda^2 I)^-1 J tau, on random
    Jacobians and on a stretched (near-singular) leg, where the damping is what keeps it finite."""
    det = ContactDetector(kinematics)
    lam2 = ContactDetectorConfig().jacobian_damping_m ** 2
    rng = np.random.default_rng(3)
    cases = [rng.normal(scale=0.2, size=(2, 3, 3)) for _ in range(20)]
    stretched = rng.normal(scale=0.2, size=(2, 3, 3))
    stretched[0, 2] = stretched[0, 1] * (1 + 1e-9)   # rank 2: a leg at full extension
    cases.append(stretched)
    for J in cases:
        tau = rng.normal(scale=5.0, size=6)
        want = np.stack([-np.linalg.solve(J[i] @ J[i].T + lam2 * np.eye(3), J[i] @ tau[3 * i:3 * i + 3])
                         for i in range(2)])
        np.testing.assert_allclose(det._forces(J, tau), want, rtol=1e-7, atol=1e-9 * np.abs(want).max())


def test_touchdown_needs_the_on_threshold_and_the_debounce(kinematics, q_stand):
    cfg = ContactDetectorConfig(force_on_n=30, force_off_n=15, touchdown_debounce_s=0.002,
                                min_swing_s=0.0)
    det = ContactDetector(kinematics, cfg, initial_contact=(False, False))
    # front: 25 N (inside the band) for 20 ms, then 40 N; back: stays at 10 N
    forces = [(25.0, 10.0)] * 40 + [(40.0, 10.0)] * 20
    states = feed(det, kinematics, q_stand, forces)
    assert not states[:40].any()
    first = int(np.argmax(states[:, 0]))
    assert first == 40 + round(0.002 / DT)        # debounced by 2 ms
    assert states[first:, 0].all() and not states[:, 1].any()


def test_liftoff_has_hysteresis(kinematics, q_stand):
    cfg = ContactDetectorConfig(force_on_n=30, force_off_n=15, liftoff_debounce_s=0.0,
                                touchdown_debounce_s=0.0, min_stance_s=0.0, min_swing_s=0.0)
    det = ContactDetector(kinematics, cfg, initial_contact=(False, False))
    forces = ([(50.0, 50.0)] * 1            # touchdown at once
              + [(20.0, 20.0)] * 60         # inside the band for 30 ms: stays down
              + [(5.0, 20.0)] * 5)          # front below off: lifts at once
    states = feed(det, kinematics, q_stand, forces)
    assert states[:61].all()
    assert not states[61:, 0].any() and states[61:, 1].all()


def test_liftoff_waits_for_the_minimum_stance(kinematics, q_stand):
    cfg = ContactDetectorConfig(liftoff_debounce_s=0.0, touchdown_debounce_s=0.0,
                                min_stance_s=0.02, min_swing_s=0.0)
    det = ContactDetector(kinematics, cfg, initial_contact=(False, False))
    states = feed(det, kinematics, q_stand, [(50.0, 50.0)] + [(5.0, 5.0)] * 60)
    liftoff = int(np.argmax(~states[:, 0]))
    assert liftoff == round(0.02 / DT)
    assert states[:liftoff].all() and not states[liftoff:].any()


def test_chatter_shorter_than_the_debounce_is_ignored(kinematics, q_stand):
    cfg = ContactDetectorConfig(liftoff_debounce_s=0.004, min_stance_s=0.0)
    det = ContactDetector(kinematics, cfg, initial_contact=(True, True))
    forces = [(5.0, 50.0), (5.0, 50.0), (50.0, 50.0)] * 30   # 1 ms dips below off
    states = feed(det, kinematics, q_stand, forces)
    assert states.all()


def test_events_are_reported_once(kinematics, q_stand):
    det = ContactDetector(kinematics, ContactDetectorConfig(touchdown_debounce_s=0.0,
                                                            min_swing_s=0.0),
                          initial_contact=(False, False))
    f = np.zeros((2, 3))
    f[:, 2] = 60.0
    tau = torques_for(kinematics, q_stand, f)
    first = det.update(0.0, q_stand, np.zeros(6), tau)
    second = det.update(DT, q_stand, np.zeros(6), tau)
    assert first.touchdown.all() and not first.liftoff.any()
    assert not second.touchdown.any()


def test_a_fast_moving_foot_is_not_in_stance(kinematics, q_stand):
    cfg = ContactDetectorConfig(touchdown_debounce_s=0.0, liftoff_debounce_s=0.0,
                                min_stance_s=0.0, min_swing_s=0.0)
    det = ContactDetector(kinematics, cfg, initial_contact=(False, False))
    # 60 N on both feet, but the base (and with it both feet) moves at 1 m/s: no touchdown
    states = feed(det, kinematics, q_stand, [(60.0, 60.0)] * 5,
                  v_base_world_m_s=np.array([1.0, 0.0, 0.0]))
    assert not states.any()
    states = feed(det, kinematics, q_stand, [(60.0, 60.0)] * 2, t0=0.01,
                  v_base_world_m_s=np.zeros(3))
    assert states[-1].all()
    # a standing foot that starts to slide is let go
    states = feed(det, kinematics, q_stand, [(60.0, 60.0)] * 2, t0=0.02,
                  v_base_world_m_s=np.array([0.0, 0.8, 0.0]))
    assert not states[-1].any()


def test_the_foot_speed_is_the_feet_s_world_velocity(kinematics, q_stand):
    """foot_speed_m_s = |v_B + R_WB (J dq + w x s)| per foot, against the same expression in
    numpy with LegKinematics' own Jacobians and positions, at random states."""
    from scipy.spatial.transform import Rotation

    det = ContactDetector(kinematics)
    rng = np.random.default_rng(11)
    for _ in range(10):
        q = q_stand + rng.uniform(-0.3, 0.3, 6)
        dq, w, v = rng.normal(size=6), rng.normal(size=3), rng.normal(size=3)
        R = Rotation.from_rotvec(rng.normal(scale=0.5, size=3)).as_matrix()
        est = det.update(0.0, q, dq, np.zeros(6), R_WB=R, v_base_world_m_s=v, omega_base_rad_s=w)
        for i, leg in enumerate(LEG_NAMES):
            sl = kinematics.leg_slice(leg)
            u = kinematics.J_foot_B(q, leg) @ dq[sl] + np.cross(w, kinematics.p_foot_B(q)[i])
            assert est.foot_speed_m_s[i] == pytest.approx(np.linalg.norm(v + R @ u), rel=1e-9)


def test_the_speed_overrules_the_force_for_a_moment_not_for_good(kinematics, q_stand):
    """A flying leg's torque spike (40 N for 5 ms) with the feet moving at 1.3 m/s is no
    touchdown; but feet that carry the robot's weight stand after max_speed_veto_s even if the
    base velocity says they move: an estimate whose velocity has run off would otherwise never get
    the kinematic update that corrects it (on a tilting ground odom ran off at 1.3 m/s for good)."""
    cfg = ContactDetectorConfig()
    v_wrong = np.array([0.0, 0.0, 1.3])
    det = ContactDetector(kinematics, cfg, initial_contact=(False, False))
    n_spike = int(round(0.005 / DT))
    states = feed(det, kinematics, q_stand, [(40.0, 40.0)] * n_spike + [(0.0, 0.0)] * 20,
                  v_base_world_m_s=v_wrong)
    assert not states.any()
    without_speed = ContactDetector(kinematics, cfg, initial_contact=(False, False))
    assert feed(without_speed, kinematics, q_stand, [(40.0, 40.0)] * n_spike).any()   # the spike alone
    det = ContactDetector(kinematics, cfg, initial_contact=(False, False))
    n = int(round(0.3 / DT))
    states = feed(det, kinematics, q_stand, [(54.0, 54.0)] * n, v_base_world_m_s=v_wrong)
    first = np.argmax(states.all(axis=1))
    assert states.all(axis=1).any() and states[first:].all()
    assert cfg.max_speed_veto_s <= first * DT <= cfg.max_speed_veto_s + cfg.touchdown_debounce_s + 2 * DT
    # and a standing foot is let go at once when it starts to slide, and stands again, loaded,
    # once the speed has overruled the force for max_speed_veto_s
    det = ContactDetector(kinematics, cfg, initial_contact=(True, True))
    states = feed(det, kinematics, q_stand, [(54.0, 54.0)] * n, t0=1.0, v_base_world_m_s=v_wrong)
    assert not states[int(round(0.05 / DT))].any() and states[-1].all()


def test_deviation_from_the_reference_evidences_touchdown(kinematics, q_stand):
    cfg = ContactDetectorConfig(touchdown_debounce_s=0.0, min_swing_s=0.0, deviation_on_m=0.02)
    det = ContactDetector(kinematics, cfg, initial_contact=(False, False))
    s = kinematics.p_foot_B(q_stand)
    ref = s.copy()
    ref[0, 2] -= 0.03        # the front foot should be 3 cm lower: it has hit the ground early
    states = feed(det, kinematics, q_stand, [(0.0, 0.0)] * 3, p_foot_ref_B=ref)
    assert states[-1].tolist() == [True, False]


def test_external_contacts_from_the_gait_win(kinematics, q_stand):
    det = ContactDetector(kinematics, initial_contact=(True, True))
    f = np.zeros((2, 3))
    f[:, 2] = 60.0
    est = det.update(0.0, q_stand, np.zeros(6), torques_for(kinematics, q_stand, f),
                     external_contact=(False, True))
    assert est.external and est.in_contact.tolist() == [False, True]
    assert est.liftoff.tolist() == [True, False]
    assert est.normal_force_n[0] == pytest.approx(60.0, rel=1e-3)   # still estimated
    with pytest.raises(ValueError):
        det.update(0.0, q_stand, np.zeros(6), np.zeros(6), external_contact=(True,))


@pytest.mark.parametrize("kwargs,key", [({"force_on_n": 10.0, "force_off_n": 20.0}, "force_on_n"),
                                        ({"min_stance_s": -1.0}, "min_stance_s"),
                                        ({"deviation_on_m": math.nan}, "deviation_on_m")])
def test_config_validation(kwargs, key):
    with pytest.raises(ConfigError) as err:
        ContactDetectorConfig(**kwargs)
    assert err.value.key == key


def test_standing_in_the_simulator(kinematics):
    from scenarios import CONTROL_PERIOD_S, StandScenario
    from nabi_sim.core.simulation import SimConfig, Simulation

    sim = Simulation(SimConfig(control_period_s=CONTROL_PERIOD_S))
    StandScenario().start(sim, kinematics)
    det = ContactDetector(kinematics, initial_contact=(False, False))
    for _ in range(400):
        sim.step()
        est = det.update_measurements(sim.joint_measurements())
    truth = sim.foot_contacts()
    assert est.in_contact.all() and truth.in_contact.all()
    # the massless-leg model leaves out the legs' own weight (2 x 1.1 kg): within 15 %
    np.testing.assert_allclose(est.normal_force_n, truth.normal_force_n, rtol=0.15)
