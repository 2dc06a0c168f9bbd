"""Eq 6.1 on known inputs, and each controller's own CoT against it."""
import numpy as np
import pytest

from nabi_study.core.cot import cost_of_transport
from nabi_study.core.design import sample_designs
from nabi_study.core.slip_raibert import simulate_step


def test_constant_and_sign_changing_power():
    t = np.linspace(0.0, 0.5, 501)
    tau = np.vstack([np.full_like(t, 10.0), np.zeros_like(t)])
    rates = np.vstack([np.full_like(t, 2.0), np.zeros_like(t)])
    # 20 W for 0.5 s = 10 J over M g x = 2 * 10 * 0.25
    assert cost_of_transport(t, tau, rates, 2.0, 10.0, 0.25) == pytest.approx(2.0)
    # negative work counts as positive (the absolute power), and so does a sign change
    assert cost_of_transport(t, tau, -rates, 2.0, 10.0, 0.25) == pytest.approx(2.0)
    wave = np.vstack([10.0 * np.sin(2 * np.pi * 4 * t), np.zeros_like(t)])
    expected = 10.0 * 2.0 * 2 / np.pi * 0.5 / 5.0  # mean |sin| = 2/pi
    assert cost_of_transport(t, wave, rates, 2.0, 10.0, 0.25) == pytest.approx(expected, rel=1e-3)
    # as printed, the power is |tau . theta_dot| (eq 6.1): opposite joint powers cancel
    both = np.vstack([tau[0], tau[0]])
    assert cost_of_transport(t, both, np.vstack([rates[0], -rates[0]]), 2.0, 10.0, 0.25,
                             power="total") == 0.0


def test_nan_torques_are_skipped_and_bad_shapes_rejected():
    t = np.array([0.0, 0.5, 1.0])
    tau = np.array([[np.nan, 1.0, 1.0], [0.0, 0.0, 0.0]])
    rates = np.ones((2, 3))
    assert cost_of_transport(t, tau, rates, 1.0, 1.0, 1.0) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="shapes"):
        cost_of_transport(t, tau[:, :2], rates, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError):
        cost_of_transport(t, tau, rates, 1.0, 1.0, 0.0)


def test_slip_raibert_integrated_cot_matches_its_recorded_step():
    design = sample_designs(1, seed=0)[0]
    L = design.leg_length_m
    sim = simulate_step(design, 0.05 * L, design.v_avg_m_s, 0.3, 1.1 * L, 0.7 * L, record=True)
    assert sim.ok, sim.failure
    traj = sim.trajectory
    recomputed = cost_of_transport(traj["t_s"], traj["tau_nm"], traj["theta_dot_rad_s"],
                                   design.mass_kg, design.g_m_s2, sim.x_step_m)
    assert sim.cot > 0.0
    assert recomputed == pytest.approx(sim.cot, rel=0.05)  # the samples are the solver's steps


def test_per_joint_power_charges_each_actuator():
    t = np.linspace(0.0, 1.0, 11)
    tau = np.vstack([np.ones_like(t), np.ones_like(t)])
    rates = np.vstack([np.ones_like(t), -np.ones_like(t)])
    assert cost_of_transport(t, tau, rates, 1.0, 1.0, 1.0, power="total") == 0.0
    assert cost_of_transport(t, tau, rates, 1.0, 1.0, 1.0, power="per_joint") == pytest.approx(2.0)
    with pytest.raises(ValueError, match="power"):
        cost_of_transport(t, tau, rates, 1.0, 1.0, 1.0, power="sum")
