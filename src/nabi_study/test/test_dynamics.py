"""The symbolic monoped dynamics against pinocchio, and energy conservation without torque."""
import numpy as np
import pinocchio as pin
import pytest

from nabi_study.core.design import MonopedDesign, sample_designs
from nabi_study.core.dynamics import impact_velocity, monoped_dynamics, stance_grf


def design_with_body_offset() -> MonopedDesign:
    """A sampled design with the body CoM moved off the hip, so every term is exercised."""
    base = sample_designs(1, seed=11)[0]
    values = base.to_dict()
    values["c0_m"] = 0.17 * base.L0_m
    return MonopedDesign(**values)


def pinocchio_monoped(design: MonopedDesign) -> tuple[pin.Model, int]:
    """The monoped built in code: x and z prismatic joints, then the body, hip and knee as
    revolute joints about -y (the module's counter-clockwise angles); returns (model, foot frame)."""
    model = pin.Model()
    model.gravity.linear = np.array([0.0, 0.0, -design.g_m_s2])
    axis = np.array([0.0, -1.0, 0.0])

    def inertia(mass, lever, moment):
        return pin.Inertia(mass, np.asarray(lever, dtype=float), np.eye(3) * moment)

    jx = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
    jz = model.addJoint(jx, pin.JointModelPZ(), pin.SE3.Identity(), "z")
    body = model.addJoint(jz, pin.JointModelRevoluteUnaligned(axis), pin.SE3.Identity(), "pitch")
    model.appendBodyToJoint(body, inertia(design.m0_kg, [design.c0_m, 0, 0], design.I0_kg_m2),
                            pin.SE3.Identity())
    hip = model.addJoint(body, pin.JointModelRevoluteUnaligned(axis), pin.SE3.Identity(), "hip")
    model.appendBodyToJoint(hip, inertia(design.m1_kg, [0, 0, -design.c1_m], design.I1_kg_m2),
                            pin.SE3.Identity())
    knee = model.addJoint(hip, pin.JointModelRevoluteUnaligned(axis),
                          pin.SE3(np.eye(3), np.array([0, 0, -design.L1_m])), "knee")
    model.appendBodyToJoint(knee, inertia(design.m2_kg, [0, 0, -design.c2_m], design.I2_kg_m2),
                            pin.SE3.Identity())
    foot = model.addFrame(pin.Frame("foot", knee, pin.SE3(np.eye(3), np.array([0, 0, -design.L2_m])),
                                    pin.FrameType.OP_FRAME))
    return model, foot


def pinocchio_terms(model, foot, q, dq):
    data = model.createData()
    H = pin.crba(model, data, q)
    H = np.triu(H) + np.triu(H, 1).T
    nle = pin.nonLinearEffects(model, data, q, dq)
    pin.forwardKinematics(model, data, q, dq, np.zeros(5))
    pin.updateFramePlacements(model, data)
    J = pin.computeFrameJacobian(model, data, q, foot, pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
    dJdq = pin.getFrameClassicalAcceleration(model, data, foot, pin.LOCAL_WORLD_ALIGNED).linear
    return H, nle, data.oMf[foot].translation[[0, 2]], J, dJdq[[0, 2]]


@pytest.fixture(scope="module")
def dyn():
    return monoped_dynamics()


def random_states(rng, count):
    for _ in range(count):
        q = np.array([rng.uniform(-1, 1), rng.uniform(0.3, 1.5), *rng.uniform(-1.2, 1.2, 3)])
        yield q, rng.uniform(-3, 3, 5)


def test_flight_dynamics_match_pinocchio(dyn):
    design = design_with_body_offset()
    p = design.as_vector()
    model, foot = pinocchio_monoped(design)
    for q, dq in random_states(np.random.default_rng(0), 20):
        H_pin, nle_pin, foot_pin, J_pin, dJdq_pin = pinocchio_terms(model, foot, q, dq)
        np.testing.assert_allclose(np.array(dyn.H(q, p)), H_pin, atol=1e-10)
        np.testing.assert_allclose(np.array(dyn.h(q, dq, p)).ravel(), nle_pin, atol=1e-9)
        np.testing.assert_allclose(np.array(dyn.foot(q, p)).ravel(), foot_pin, atol=1e-12)
        np.testing.assert_allclose(np.array(dyn.J_foot(q, p)), J_pin, atol=1e-12)
        np.testing.assert_allclose(np.array(dyn.dJdq_foot(q, dq, p)).ravel(), dJdq_pin, atol=1e-9)


def test_stance_dynamics_match_pinocchio_with_the_foot_pinned(dyn):
    """Reduced stance accelerations and the GRF equal pinocchio's contact-constrained (KKT)
    solution of the 5-DoF model (eq 6.10) at the same state and torque."""
    design = design_with_body_offset()
    p = design.as_vector()
    model, foot = pinocchio_monoped(design)
    rng = np.random.default_rng(1)
    for _ in range(20):
        qr = np.array([rng.uniform(-0.3, 0.3), rng.uniform(0.2, 1.2), rng.uniform(-1.5, -0.2)])
        dqr = rng.uniform(-3, 3, 3)
        tau = rng.uniform(-50, 50, 2)
        q = np.array(dyn.q_full(qr, 0.3, p)).ravel()
        dq = np.array(dyn.dq_full(qr, dqr, p)).ravel()
        np.testing.assert_allclose(np.array(dyn.foot(q, p)).ravel(), [0.3, 0.0], atol=1e-12)
        H, nle, _, J, dJdq = pinocchio_terms(model, foot, q, dq)
        kkt = np.block([[H, -J.T], [J, np.zeros((2, 2))]])
        rhs = np.concatenate([np.concatenate([np.zeros(3), tau]) - nle, -dJdq])
        solution = np.linalg.solve(kkt, rhs)
        ddq_pin, grf_pin = solution[:5], solution[5:]
        ddqr = np.linalg.solve(np.array(dyn.Hr(qr, p)),
                               np.concatenate([[0.0], tau]) - np.array(dyn.hr(qr, dqr, p)).ravel())
        np.testing.assert_allclose(ddqr, ddq_pin[2:], atol=1e-8)
        np.testing.assert_allclose(np.array(stance_grf(dyn, qr, dqr, ddqr, p)).ravel(), grf_pin,
                                   atol=1e-7)


def rk4(f, x, dt_s, steps):
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt_s * k1)
        k3 = f(x + 0.5 * dt_s * k2)
        k4 = f(x + dt_s * k3)
        x = x + dt_s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_energy_is_conserved_in_flight_and_stance_without_torque(dyn):
    design = sample_designs(1, seed=3)[0]
    p = design.as_vector()

    def flight(x):
        ddq = np.linalg.solve(np.array(dyn.H(x[:5], p)), -np.array(dyn.h(x[:5], x[5:], p)).ravel())
        return np.concatenate([x[5:], ddq])

    def stance(x):
        ddq = np.linalg.solve(np.array(dyn.Hr(x[:3], p)), -np.array(dyn.hr(x[:3], x[3:], p)).ravel())
        return np.concatenate([x[3:], ddq])

    x0 = np.array([0.0, 1.0, 0.1, 0.5, -0.9, 1.0, 0.5, 2.0, -4.0, 3.0])
    x1 = rk4(flight, x0, 1e-3, 400)
    e0, e1 = (float(dyn.energy(x[:5], x[5:], p)) for x in (x0, x1))
    assert abs(e1 - e0) < 1e-6 * abs(e0)
    assert np.linalg.norm(x1[5:] - x0[5:]) > 1.0  # the test moved something
    xr0 = np.array([0.0, 0.4, -0.8, 0.5, -1.0, 1.5])
    xr1 = rk4(stance, xr0, 1e-3, 200)
    e0, e1 = (float(dyn.energy_r(x[:3], x[3:], p)) for x in (xr0, xr1))
    assert abs(e1 - e0) < 1e-6 * abs(e0)


def test_touchdown_impact_stops_the_foot_and_keeps_momentum_about_the_foot(dyn):
    design = sample_designs(1, seed=5)[0]
    p = design.as_vector()
    q = np.array([0.0, 0.5, 0.05, 0.4, -0.7])
    dq_minus = np.array([2.0, -1.5, 0.3, -0.5, 1.0])
    dq_plus, impulse = impact_velocity(dyn, q, dq_minus, p)
    np.testing.assert_allclose(np.array(dyn.J_foot(q, p)) @ dq_plus, 0.0, atol=1e-12)
    assert impulse[1] > 0.0  # a descending foot is pushed up
    # linear momentum changes by the impulse exactly
    mass = design.mass_kg
    v_minus = np.array(dyn.dcom(q, dq_minus, p)).ravel()
    v_plus = np.array(dyn.dcom(q, dq_plus, p)).ravel()
    np.testing.assert_allclose(mass * (v_plus - v_minus), impulse, atol=1e-10)
    # and the kinetic energy drops (perfectly inelastic)
    assert float(dyn.energy(q, dq_plus, p)) < float(dyn.energy(q, dq_minus, p))
