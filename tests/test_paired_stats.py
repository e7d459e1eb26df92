"""The paired test the study report uses: exact sign flips over participants, effect size, and
what a tiny cohort can and cannot show."""

from __future__ import annotations

import math

import pytest

from exorun.metrics.stats import distinct_bootstrap_resamples, paired_sign_flip_test


def test_three_people_can_never_be_significant():
    test = paired_sign_flip_test([0.5, 0.6, 0.7])  # all improve, clearly
    assert test.n == 3 and test.min_attainable_p == 0.25
    assert test.p_value == pytest.approx(0.25)  # the observed signs and their mirror, of 8
    assert test.effect_size_dz == pytest.approx(0.6 / 0.1)


def test_the_exact_p_value_counts_sign_flips():
    # Differences 1, 2, 3, -4: |mean| = 0.5; flips with |mean| ≥ 0.5 are 12 of the 16.
    test = paired_sign_flip_test([1.0, 2.0, 3.0, -4.0])
    flips = [(s1, s2, s3, s4) for s1 in (-1, 1) for s2 in (-1, 1) for s3 in (-1, 1) for s4 in (-1, 1)]
    expected = sum(abs((s1 * 1 + s2 * 2 + s3 * 3 - s4 * 4) / 4) >= 0.5 for s1, s2, s3, s4 in flips) / 16
    assert test.p_value == pytest.approx(expected)


def test_a_consistent_effect_over_many_people_is_detected_and_none_is_not():
    assert paired_sign_flip_test([0.3 + 0.01 * i for i in range(10)]).p_value < 0.01
    assert paired_sign_flip_test([(-1) ** i * 0.3 for i in range(10)]).p_value == pytest.approx(1.0)
    big = paired_sign_flip_test([0.2] * 20, seed=1)  # beyond the exact limit: Monte Carlo, seeded
    assert big.p_value < 0.001 and big.effect_size_dz is None  # SD 0: no d_z


def test_no_data_and_the_bootstrap_count():
    assert paired_sign_flip_test([]).p_value is None
    assert distinct_bootstrap_resamples(3) == 10 and distinct_bootstrap_resamples(30) == math.comb(59, 30)
