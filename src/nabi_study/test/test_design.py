"""The design sampler of Table 6.1."""
import numpy as np
import pytest

from nabi_study.core.design import (TABLE_6_1, MonopedDesign, design_from_ratios, design_ratios,
                                    sample_designs)


def test_sampled_ratios_lie_in_table_6_1_and_cover_it():
    designs = sample_designs(400, seed=7)
    ratios = np.array([[design_ratios(d)[k] for k in TABLE_6_1] for d in designs])
    low = np.array([b[0] for b in TABLE_6_1.values()])
    high = np.array([b[1] for b in TABLE_6_1.values()])
    assert np.all(ratios >= low - 1e-12) and np.all(ratios <= high + 1e-12)
    # uniform draws: 400 samples reach the outer tenth of every interval at both ends
    span = high - low
    assert np.all(ratios.min(axis=0) < low + 0.1 * span)
    assert np.all(ratios.max(axis=0) > high - 0.1 * span)
    # and their mean is near the middle (4 standard errors of a uniform mean)
    assert np.all(np.abs(ratios.mean(axis=0) - (low + high) / 2) < 4 * span / np.sqrt(12 * 400))


def test_sampling_is_seeded_and_prefix_stable():
    a = sample_designs(5, seed=3)
    assert a == sample_designs(5, seed=3)
    assert a[:2] == sample_designs(2, seed=3)  # design i depends on (seed, i) only
    assert a != sample_designs(5, seed=4)


def test_ratios_round_trip_to_physical_parameters():
    ratios = {k: (lo + hi) / 2 for k, (lo, hi) in TABLE_6_1.items()}
    design = design_from_ratios(ratios)
    back = design_ratios(design)
    for key, value in ratios.items():
        assert back[key] == pytest.approx(value, rel=1e-12)
    assert design.c0_m == 0.0  # Table 6.1 has no body CoM offset: at the hip
    assert design.mass_kg == pytest.approx(design.m0_kg / (1 - ratios["leg_mass_share"]))


def test_derived_speed_and_torque_limit():
    design = sample_designs(1, seed=0)[0]
    L = design.L1_m + design.L2_m
    assert design.v_avg_m_s ** 2 / (design.g_m_s2 * L) == pytest.approx(design.froude)
    assert design.torque_limit_nm == pytest.approx(design.g_m_s2 * L * design.mass_kg)


def test_invalid_designs_are_rejected():
    values = sample_designs(1, seed=0)[0].to_dict()
    with pytest.raises(ValueError, match="m1_kg"):
        MonopedDesign(**{**values, "m1_kg": -1.0})
    with pytest.raises(ValueError, match="on their links"):
        MonopedDesign(**{**values, "c1_m": 2 * values["L1_m"]})
    with pytest.raises(ValueError, match="count"):
        sample_designs(-1, seed=0)
