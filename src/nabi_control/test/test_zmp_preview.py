"""ZMP preview controller (dissertation 2.3.2, eqs 2.1-2.16; Kajita 2003).

Cross-checks: the model against the matrix exponential of eq 2.2, the Riccati iteration and
the gains against scipy's `solve_discrete_are` with gains rebuilt here from the closed forms;
closed-loop behaviour on a step (tracking, anticipation) and on a footstep pattern.
"""
import ast
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from nabi_model.errors import ConfigError
from nabi_control.core import zmp_preview as zp
from nabi_control.core.zmp_preview import (ZmpPreviewConfig, ZmpPreviewController,
                                           cart_table_model, plan_com_trajectory, preview_gains,
                                           zmp_reference_from_footsteps)

# A short horizon keeps the tests fast on a busy machine; the gains have decayed by 0.3%.
FAST = dict(dt_s=0.01, preview_horizon_s=1.2)


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _scipy_gains(config):
    """Independent gains: scipy's DARE, then the closed forms with explicit matrix powers."""
    t, h = config.dt_s, config.com_height_m / config.gravity_m_per_s2
    # Eq 2.2 discretised by the matrix exponential of the (A, b) block (zero-order hold).
    m = np.zeros((4, 4))
    m[0, 1] = m[1, 2] = m[2, 3] = 1.0
    e = scipy.linalg.expm(m * t)
    a, b, c = e[:3, :3], e[:3, 3], np.array([1.0, 0.0, -h])
    qx = np.diag(config.q_x)
    r = np.array([[config.r_jerk]])
    n = config.preview_steps
    if config.integral_action:
        aa = np.block([[np.ones((1, 1)), (c @ a)[None, :]], [np.zeros((3, 1)), a]])
        bb = np.concatenate(([c @ b], b))[:, None]
        qq = scipy.linalg.block_diag([[config.q_e]], qx)
        p = scipy.linalg.solve_discrete_are(aa, bb, qq, r)
        s = (r + bb.T @ p @ bb).item()
        k = (bb.T @ p @ aa).ravel() / s
        acl = aa - bb @ k[None, :]
        ii = np.array([1.0, 0.0, 0.0, 0.0])
        g_p = [-k[0]] + [(bb.T @ (-np.linalg.matrix_power(acl.T, j) @ p @ ii)).item() / s
                         for j in range(1, n)]
        return p, k[0], k[1:], np.array(g_p)
    p = scipy.linalg.solve_discrete_are(a, b[:, None], config.q_e * np.outer(c, c) + qx, r)
    s = (r + b @ p @ b).item()
    k = (b @ p @ a) / s
    acl = a - np.outer(b, k)
    f = [float(b @ np.linalg.matrix_power(acl.T, i) @ c) * config.q_e / s for i in range(n)]
    return p, 0.0, k, -np.array(f)


def test_model_is_the_exact_discretisation_of_eq_2_2():
    a, b, c = cart_table_model(0.005, 0.55, 9.81)
    m = np.zeros((4, 4))
    m[0, 1] = m[1, 2] = m[2, 3] = 1.0
    e = scipy.linalg.expm(m * 0.005)
    np.testing.assert_allclose(a, e[:3, :3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(b, e[:3, 3], rtol=1e-12)
    np.testing.assert_allclose(c, [1.0, 0.0, -0.55 / 9.81])


@pytest.mark.parametrize("integral_action", [True, False])
def test_gains_match_scipy_riccati(integral_action):
    rng = np.random.default_rng(6)
    configs = [ZmpPreviewConfig(integral_action=integral_action, preview_horizon_s=1.6)]
    for _ in range(2):
        configs.append(ZmpPreviewConfig(
            integral_action=integral_action, dt_s=float(rng.choice([0.005, 0.01])),
            com_height_m=float(rng.uniform(0.3, 0.9)), preview_horizon_s=1.0,
            q_e=float(rng.uniform(0.5, 2.0)), r_jerk=float(10 ** rng.uniform(-7, -5)),
            q_x=tuple(float(w) for w in rng.uniform(0.0, 1.0, 3) * [1.0, 0.1, 0.01])))
    worst = 0.0
    for config in configs:
        gains = preview_gains(config)
        p, g_i, g_x, g_p = _scipy_gains(config)
        errors = [_rel(gains.p, p), _rel(gains.g_x, g_x), _rel(gains.g_p, g_p)]
        if integral_action:
            errors.append(abs(gains.g_i - g_i) / abs(g_i))
        worst = max(worst, *errors)
    print(f"worst relative gain difference vs scipy (integral_action={integral_action}): "
          f"{worst:.2e}")
    assert worst < 1e-8


def _step_response(config, t_step_s=2.0, step_m=0.1, duration_s=5.0):
    controller = ZmpPreviewController(config)
    n = controller.preview_steps
    k_total = int(round(duration_s / config.dt_s))
    t = np.arange(k_total + n + 1) * config.dt_s
    ref = np.where(t >= t_step_s, step_m, 0.0)
    com, zmp = np.zeros(k_total + 1), np.zeros(k_total + 1)
    for k in range(k_total):
        state, zmp[k + 1] = controller.step(ref[k:k + n + 1])
        com[k + 1] = state[0]
    return t[:k_total + 1], ref[:k_total + 1], com, zmp


@pytest.mark.parametrize("integral_action", [True, False])
def test_zmp_tracks_a_step_and_the_com_anticipates_it(integral_action):
    config = ZmpPreviewConfig(integral_action=integral_action, **FAST)
    t, ref, com, zmp = _step_response(config)
    before = t < 2.0 - 1e-9
    # Anticipation: the CoM is already well on its way when the reference steps...
    com_at_step = com[np.searchsorted(t, 2.0 - 1e-9) - 1]
    assert 0.02 < com_at_step < 0.08
    assert com[np.searchsorted(t, 1.7)] > 1e-3
    # ...and the ZMP moves the other way first (the cart-table's non-minimum phase).
    assert zmp[before].min() < -1e-3
    # Settling: within 1 mm of the step 1 s after it, and the CoM comes to rest over it.
    settled = t >= 3.0
    err_settled = np.max(np.abs(zmp[settled] - ref[settled]))
    print(f"step (integral_action={integral_action}): CoM at the step {com_at_step * 1e3:.1f} mm, "
          f"ZMP error 1 s after {err_settled * 1e6:.2f} um, final CoM {com[-1] * 1e3:.3f} mm")
    if integral_action:
        assert err_settled < 1e-4
        assert abs(com[-1] - 0.1) < 1e-4
    else:
        # Eq 2.13 has no integral: truncating the preview at N leaves the offset
        # 1 - sum(f_i) / K_1 of a step (u = 0 at rest needs K x = sum f_i p_ref).
        gains = preview_gains(config)
        offset = 0.1 * (1.0 + gains.g_p.sum() / gains.g_x[0])
        print(f"  eq 2.13 truncation offset predicted {offset * 1e3:.3f} mm")
        assert abs((0.1 - com[-1]) - offset) < 1e-5
        assert err_settled < abs(offset) + 1e-4 < 2e-3


def test_two_axes_are_the_same_code_path_as_one():
    config = ZmpPreviewConfig(**FAST)
    rng = np.random.default_rng(2)
    n = config.preview_steps
    ref = np.cumsum(rng.normal(0.0, 0.002, (60 + n + 1, 2)), axis=0)
    both = ZmpPreviewController(config, np.zeros((3, 2)))
    singles = [ZmpPreviewController(config) for _ in range(2)]
    singles[1].gains = singles[0].gains
    for k in range(60):
        x2, p2 = both.step(ref[k:k + n + 1])
        for axis in range(2):
            x1, p1 = singles[axis].step(ref[k:k + n + 1, axis])
            np.testing.assert_allclose(x2[:, axis], x1, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(p2[axis], p1, rtol=1e-12, atol=1e-14)


def _walk():
    # NABi-1 style: feet alternate sideways (+-0.08 m in y) while advancing 0.08 m in x.
    footsteps = np.array([[0.08 * i, 0.08 * (-1) ** i] for i in range(8)])
    return footsteps, 0.6, 0.2


def test_footstep_reference_has_the_chapter_shape():
    footsteps, t_ss, t_ds = _walk()
    ref = zmp_reference_from_footsteps(footsteps, t_ss, t_ds, 0.01, hold_s=0.5)
    n_ss = int(round(t_ss / 0.01))
    for i in range(footsteps.shape[0]):
        rows = ref.zmp_ref_m[ref.support_index == i]
        assert rows.shape[0] == n_ss
        np.testing.assert_allclose(rows, np.tile(footsteps[i], (n_ss, 1)))
    np.testing.assert_allclose(ref.zmp_ref_m[0], 0.5 * (footsteps[0] + footsteps[1]))
    np.testing.assert_allclose(ref.zmp_ref_m[-1], 0.5 * (footsteps[-1] + footsteps[-2]))
    # Piecewise linear, continuous: no jump larger than one double-support ramp increment.
    ramp = np.max(np.linalg.norm(np.diff(footsteps, axis=0), axis=1)) / int(round(t_ds / 0.01))
    assert np.max(np.linalg.norm(np.diff(ref.zmp_ref_m, axis=0), axis=1)) <= ramp + 1e-12


def test_footstep_plan_keeps_the_zmp_close_to_its_reference():
    footsteps, t_ss, t_ds = _walk()
    config = ZmpPreviewConfig(**FAST)
    plan = plan_com_trajectory(config, footsteps, t_ss, t_ds, hold_s=1.5)
    err = np.linalg.norm(plan.zmp_m - plan.reference.zmp_ref_m, axis=1)
    swing_y = np.ptp(plan.com_m[:, 1][plan.reference.support_index >= 0])
    print(f"footstep plan: max ZMP error {err.max() * 1e3:.2f} mm, "
          f"RMS {np.sqrt(np.mean(err ** 2)) * 1e3:.2f} mm, "
          f"lateral CoM swing {swing_y * 1e3:.1f} mm")
    assert err.max() < 0.01
    # Every single-support ZMP stays within 1 cm of its foot centre (well inside a foot).
    ss = plan.reference.support_index >= 0
    assert np.max(np.linalg.norm(plan.zmp_m[ss] - footsteps[plan.reference.support_index[ss]],
                                 axis=1)) < 0.01
    # The CoM swings less than the feet (the cart-table's smoothing) and ends at rest.
    assert 0.0 < swing_y < 2 * 0.08
    np.testing.assert_allclose(plan.com_m[-1], plan.reference.zmp_ref_m[-1], atol=2e-3)
    assert np.max(np.abs(plan.com_vel_m_s[-1])) < 5e-3


@pytest.mark.parametrize("key, kwargs", [
    ("zmp_preview.dt_s", dict(dt_s=0.0)),
    ("zmp_preview.dt_s", dict(dt_s=float("nan"))),
    ("zmp_preview.com_height_m", dict(com_height_m=-0.5)),
    ("zmp_preview.gravity_m_per_s2", dict(gravity_m_per_s2=0.0)),
    ("zmp_preview.preview_horizon_s", dict(preview_horizon_s=0.0)),
    ("zmp_preview.preview_horizon_s", dict(preview_horizon_s=0.001, dt_s=0.005)),
    ("zmp_preview.q_e", dict(q_e=0.0)),
    ("zmp_preview.r_jerk", dict(r_jerk=-1e-6)),
    ("zmp_preview.r_jerk", dict(r_jerk="1e-6")),
    ("zmp_preview.q_x", dict(q_x=(1.0, 0.0))),
    ("zmp_preview.q_x[1]", dict(q_x=(0.0, -1.0, 0.0))),
    ("zmp_preview.integral_action", dict(integral_action=1)),
    ("zmp_preview.riccati_max_iterations", dict(riccati_max_iterations=0)),
])
def test_bad_config_names_the_key(key, kwargs):
    with pytest.raises(ConfigError) as info:
        ZmpPreviewConfig(**kwargs)
    assert info.value.key == key
    assert key in str(info.value)


def test_riccati_iteration_fails_loudly_when_it_cannot_converge():
    config = ZmpPreviewConfig(riccati_max_iterations=3)
    with pytest.raises(ArithmeticError):
        preview_gains(config)


def test_core_knows_nothing_of_ros():
    tree = ast.parse(Path(zp.__file__).read_text())
    roots = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
             for a in n.names}
    roots |= {n.module.split(".")[0] for n in ast.walk(tree)
              if isinstance(n, ast.ImportFrom) and n.module}
    assert not roots & {"rclpy", "scipy"}
