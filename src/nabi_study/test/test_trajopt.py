"""The trajectory-optimised controller: one real IPOPT solve and the constraints of section 6.5
checked on its solution; the collocation matrices of eqs 6.19-6.22."""
import numpy as np
import pytest

from nabi_study.core.collocation import integration_matrix, radau_points
from nabi_study.core.cot import cost_of_transport
from nabi_study.core.design import sample_designs
from nabi_study.core.dynamics import monoped_dynamics
from nabi_study.core.trajopt import (DT_MAX_S, DT_MIN_S, MeshConfig, replay_flight_phase,
                                     solve_trajopt)


def test_radau_integration_matrix_integrates_polynomials_exactly():
    for degree in (1, 2, 3, 4):
        t = radau_points(degree)
        assert t[-1] == pytest.approx(1.0) and np.all(np.diff(t) > 0) and t[0] > 0
        A = integration_matrix(t)
        for k in range(degree):  # eq 6.23 is exact for x_dot of degree < N
            np.testing.assert_allclose(A @ ((k + 1) * t ** k), t ** (k + 1), atol=1e-12)
        # Radau quadrature (the last row) is exact to degree 2N - 2
        assert A[-1] @ t ** (2 * degree - 2) == pytest.approx(1.0 / (2 * degree - 1))


@pytest.fixture(scope="module")
def solved():
    design = sample_designs(1, seed=0)[0]
    result = solve_trajopt(design, seed=[0, 0, 0, 0], mesh=MeshConfig(intervals=6))
    return design, result


def test_solution_is_a_periodic_step_at_the_average_speed(solved):
    design, result = solved
    assert result.converged, result.status
    q = np.array(result.trajectory["q"])
    np.testing.assert_allclose(q[:, -1] - q[:, 0], [result.x_step_m, 0, 0, 0, 0], atol=1e-6)
    assert result.x_step_m / result.t_step_s == pytest.approx(design.v_avg_m_s, rel=1e-6)
    assert all(DT_MIN_S - 1e-9 <= dt <= DT_MAX_S + 1e-9 for dt in result.phase_durations_s)
    tau = np.array(result.trajectory["tau_nm"], dtype=float)
    assert np.nanmax(np.abs(tau)) <= design.torque_limit_nm * (1 + 1e-6)


def test_feet_stay_above_ground_and_the_stance_foot_stays_put(solved):
    design, result = solved
    dyn = monoped_dynamics()
    p = design.as_vector()
    q = np.array(result.trajectory["q"])
    phase = np.array(result.trajectory["phase"])
    feet = np.array([np.array(dyn.foot(q[:, k], p)).ravel() for k in range(q.shape[1])])
    assert feet[:, 1].min() > -1e-6
    stance = feet[phase == 1]
    np.testing.assert_allclose(stance[:, 1], 0.0, atol=1e-9)
    np.testing.assert_allclose(stance[:, 0], stance[0, 0], atol=1e-9)
    assert np.any(feet[phase != 1, 1] > 1e-3)  # and it does fly


def test_reported_cot_is_eq_6_1_of_the_solution(solved):
    design, result = solved
    traj = result.trajectory
    trapezoid = cost_of_transport(traj["t_s"], traj["tau_nm"], traj["theta_dot_rad_s"],
                                  design.mass_kg, design.g_m_s2, result.x_step_m)
    assert result.cot > 0.0
    # Radau quadrature (the solver's) against the trapezoid on the same nodes, which is only
    # a rough integral on 19 nodes a phase (0.0349 against 0.0414 when written)
    assert trapezoid == pytest.approx(result.cot, rel=0.25)


def test_replaying_the_descent_torques_open_loop_lands_where_the_collocation_does(solved):
    """The collocated flight obeys eq 6.4: its torques, replayed through an ODE solver from
    its apex state, bring the hip to within millimetres of the collocated touchdown state."""
    design, result = solved
    end, last = replay_flight_phase(design, result.trajectory, 0)
    q = np.array(result.trajectory["q"])
    assert np.linalg.norm(end[:2] - q[:2, last]) < 5e-3
    dyn = monoped_dynamics()
    foot = np.array(dyn.foot(end[:5], design.as_vector())).ravel()
    assert abs(foot[1]) < 0.02  # the replayed foot arrives at the ground too
