"""The SLIP embedding (eqs 6.5, 6.13) and the step simulation of the SLIP-Raibert controller."""
import numpy as np
import pytest

from nabi_study.core.design import sample_designs
from nabi_study.core.dynamics import monoped_dynamics
from nabi_study.core.slip_raibert import (_closed_loop, leg_angles_for, optimise_slip_raibert,
                                          simulate_step, table_6_2)


def test_stance_torques_embed_the_slip_in_the_com():
    """Unsaturated and without the pitch PD, the CoM accelerates as the SLIP point mass."""
    design = sample_designs(1, seed=2)[0]
    p = design.as_vector()
    dyn = monoped_dynamics()
    loop = _closed_loop()
    rng = np.random.default_rng(0)
    stiffness = 10 * design.mass_kg * design.g_m_s2 / (0.7 * design.leg_length_m)
    for _ in range(10):
        xr = np.concatenate([rng.uniform(-0.2, 0.2, 1), rng.uniform(0.3, 1.0, 1),
                             rng.uniform(-1.4, -0.4, 1), rng.uniform(-2, 2, 3)])
        l0_plus = 0.75 * design.leg_length_m
        dx, tau, grf, tau_slip = (np.array(v).ravel() for v in loop.stance(
            xr, [l0_plus, stiffness, 0.0, 0.0], p, 1e9))
        np.testing.assert_allclose(tau, tau_slip)
        l_vec = np.array(dyn.com_r(xr[:3], p)).ravel()
        l_m = np.linalg.norm(l_vec)
        acc_slip = stiffness * (l0_plus - l_m) * l_vec / l_m / design.mass_kg + [0, -design.g_m_s2]
        acc = np.array(dyn.J_com_r(xr[:3], p)) @ dx[3:] \
            + np.array(dyn.dJdq_com_r(xr[:3], xr[3:], p)).ravel()
        np.testing.assert_allclose(acc, acc_slip, atol=1e-8)  # eq 6.5 in the CoM
        # GRF = the spring force along the leg
        np.testing.assert_allclose(grf, stiffness * (l0_plus - l_m) * l_vec / l_m, atol=1e-7)


def test_touchdown_pose_inverse_kinematics():
    design = sample_designs(1, seed=1)[0]
    dyn = monoped_dynamics()
    p = design.as_vector()
    th = leg_angles_for(design, 0.7 * design.leg_length_m, 0.25)
    assert th is not None and th[0] > th[1]  # knee forward
    q = np.array([0.0, 0.0, 0.0, th[0], th[1] - th[0]])
    leg = np.array(dyn.foot(q, p)).ravel() - np.array(dyn.com(q, p)).ravel()
    assert np.linalg.norm(leg) == pytest.approx(0.7 * design.leg_length_m)
    assert np.arctan2(leg[0], -leg[1]) == pytest.approx(0.25)
    assert leg_angles_for(design, 2.0 * design.leg_length_m, 0.0) is None  # out of reach


def test_a_simulated_step_goes_through_all_three_phases():
    design = sample_designs(1, seed=0)[0]
    L = design.leg_length_m
    sim = simulate_step(design, 0.05 * L, design.v_avg_m_s, 0.3, 1.1 * L, 0.7 * L, record=True)
    assert sim.ok, sim.failure
    assert all(d > 0 for d in sim.phase_durations_s)
    assert sorted(set(sim.trajectory["phase"])) == [0, 1, 2]
    assert np.all(np.abs(sim.trajectory["tau_nm"]) <= design.torque_limit_nm + 1e-9)
    foot_z = [float(monoped_dynamics().foot(q, design.as_vector())[1])
              for q in np.array(sim.trajectory["q"]).T]
    assert min(foot_z) > -0.011 * L


def test_optimised_controller_is_periodic_at_the_average_speed():
    design = sample_designs(1, seed=0)[0]
    bounds = table_6_2(design)
    result = optimise_slip_raibert(design, seed=[0, 0, 1, 2], max_iter=40)  # z0, l0 drawn
    assert result.converged, result.status
    v = result.variables
    for name, value in v.items():
        assert bounds[name][0] - 1e-9 <= value <= bounds[name][1] + 1e-9
    assert result.x_step_m / result.t_step_s == pytest.approx(design.v_avg_m_s, rel=1e-4)
    assert result.cot > 0.0
