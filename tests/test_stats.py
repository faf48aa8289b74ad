"""fleet.tools.experiments.stats against small cases worked out by hand, and against the paper's Tables 3 and 4."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.tools.experiments.stats import (
    BOOTSTRAP_RESAMPLES,
    CONFIDENCE,
    censor_at_limit,
    describe,
    paired_t,
    welch_t,
    wilcoxon_n_from_rank_sums,
    wilcoxon_signed_rank,
)


def test_wilcoxon_six_pairs_by_hand():
    a = np.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
    b = np.array([15.0, 18.0, 33.0, 40.0, 53.0, 61.0])
    # d = b - a = [5, -2, 3, 0, 3, 1]
    # the zero (pair 4) is dropped: n = 5 nonzero differences
    # |d| = 5, 2, 3, 3, 1 -> sorted 1, 2, 3, 3, 5 -> ranks 1, 2, 3.5, 3.5, 5 (the tied 3s share (3+4)/2)
    # negative ranks: d = -2 -> rank 2                       R- = 2
    # positive ranks: d = 5, 3, 3, 1 -> 5 + 3.5 + 3.5 + 1   R+ = 13
    # check: R- + R+ = 15 = n(n+1)/2 = 5*6/2
    # z: E[T] = n(n+1)/4 = 7.5
    #    Var[T] = n(n+1)(2n+1)/24 - sum(t^3 - t)/48 = 5*6*11/24 - (8 - 2)/48 = 13.75 - 0.125 = 13.625
    #    z = (min(R-, R+) - 7.5) / sqrt(13.625) = (2 - 7.5) / 3.6912057 = -1.4900280
    # p = 2 * Phi(-1.4900280) = erfc(1.4900280 / sqrt(2)) = 0.1362169
    w = wilcoxon_signed_rank(a, b)
    assert w.neg_rank_sum == 2.0
    assert w.pos_rank_sum == 13.0
    assert (w.n_pairs, w.n_nonzero, w.n_zero) == (6, 5, 1)
    z_hand = (2.0 - 7.5) / math.sqrt(13.75 - 0.125)
    assert w.z == pytest.approx(z_hand, rel=1e-12)
    assert w.z == pytest.approx(-1.4900280, abs=1e-6)
    assert w.p == pytest.approx(math.erfc(-z_hand / math.sqrt(2.0)), rel=1e-12)
    assert w.p == pytest.approx(0.1362169, abs=1e-6)
    assert w.median_diff == 2.0  # median of [-2, 0, 1, 3, 3, 5] = (1 + 3)/2


def test_wilcoxon_sign_convention_is_b_minus_a():
    # a is faster (smaller times) in most pairs, as the coordinated team in Table 3: positive ranks win
    a = np.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
    b = np.array([15.0, 18.0, 33.0, 40.0, 53.0, 61.0])
    ab, ba = wilcoxon_signed_rank(a, b), wilcoxon_signed_rank(b, a)
    assert ab.pos_rank_sum > ab.neg_rank_sum
    assert (ba.neg_rank_sum, ba.pos_rank_sum) == (ab.pos_rank_sum, ab.neg_rank_sum)
    assert ba.z == ab.z <= 0.0
    assert ba.p == ab.p


def test_wilcoxon_censored_counts_and_zeros_from_both_censored():
    # two pairs never seen in either condition: both enter at the limit, so their difference is zero
    limit_s = 400.0
    a_cens = np.array([False, True, False, True, False])
    b_cens = np.array([False, True, True, True, False])
    a = censor_at_limit(np.array([50.0, 0.0, 100.0, 0.0, 120.0]), a_cens, limit_s)
    b = censor_at_limit(np.array([80.0, 0.0, 0.0, 0.0, 110.0]), b_cens, limit_s)
    assert a.tolist() == [50.0, 400.0, 100.0, 400.0, 120.0]
    w = wilcoxon_signed_rank(a, b, a_cens, b_cens)
    assert (w.n_censored_a, w.n_censored_b, w.n_both_censored) == (2, 3, 2)
    assert (w.n_zero, w.n_nonzero) == (2, 3)
    # d = [30, 0, 300, 0, -10] -> nonzero |d| 30, 300, 10 -> ranks 2, 3, 1: R- = 1, R+ = 5
    assert (w.neg_rank_sum, w.pos_rank_sum) == (1.0, 5.0)


def test_wilcoxon_all_zero_is_nan():
    w = wilcoxon_signed_rank(np.array([400.0, 400.0]), np.array([400.0, 400.0]))
    assert math.isnan(w.z) and math.isnan(w.p)
    assert (w.n_nonzero, w.n_zero, w.neg_rank_sum, w.pos_rank_sum) == (0, 2, 0.0, 0.0)


@pytest.mark.parametrize(
    ("neg", "pos", "n", "z", "p"),
    [
        # Table 3 (coordinated vs non-coordinated, 50 trials each)
        (59.00, 682.00, 38, -4.518, 0.000),
        (234.50, 626.50, 41, -2.540, 0.011),
        (475.00, 653.00, 47, -0.942, 0.346),
        # Table 4 (pairwise population sizes)
        (170.50, 1005.50, 48, -4.283, 0.000),
        (1.00, 1274.00, 50, -6.144, 0.000),
        (369.50, 806.50, 48, -2.241, 0.025),
        (309.00, 966.00, 50, -3.171, 0.002),
    ],
)
def test_paper_rank_sums_follow_our_conventions(neg, pos, n, z, p):
    import scipy.stats as st  # here: its import is 1.3 CPU-s of every worker's collection

    # the paper's rank sums add up to n(n+1)/2 with n <= 50 (zeros dropped); its z is the normal
    # approximation on the smaller sum, never positive; the untied variance n(n+1)(2n+1)/24 gives it to
    # within 0.001, the paper's |z| being at least as large (a tie correction only shrinks the variance);
    # its p is two-sided from its z
    assert wilcoxon_n_from_rank_sums(neg, pos) == n
    z_untied = (min(neg, pos) - n * (n + 1) / 4) / math.sqrt(n * (n + 1) * (2 * n + 1) / 24)
    assert z_untied == pytest.approx(z, abs=1e-3)
    assert abs(z) >= abs(z_untied) - 5e-4
    assert 2 * st.norm.sf(abs(z)) == pytest.approx(p, abs=5e-4)


def test_wilcoxon_n_rejects_non_triangular():
    with pytest.raises(ValueError):
        wilcoxon_n_from_rank_sums(1.0, 1.0)


def test_paired_t_four_pairs_by_hand():
    import scipy.stats as st  # here: its import is 1.3 CPU-s of every worker's collection

    a = np.array([1.0, 2.0, 3.0, 4.0])
    b = np.array([2.0, 2.0, 5.0, 7.0])
    # d = a - b = [-1, 0, -2, -3], mean(d) = -6/4 = -1.5
    # d - mean = [0.5, 1.5, -0.5, -1.5], squares 0.25 + 2.25 + 0.25 + 2.25 = 5, var = 5/3, sd = 1.2909944
    # se = sd / sqrt(4) = 0.6454972, t = -1.5 / 0.6454972 = -2.3237900, df = 3
    # p = 2 * P(T_3 > 2.3237900) = 0.1027281
    r = paired_t(a, b)
    t_hand = -1.5 / (math.sqrt(5.0 / 3.0) / 2.0)
    assert r.statistic_t == pytest.approx(t_hand, rel=1e-12)
    assert r.statistic_t == pytest.approx(-2.3237900, abs=1e-6)
    assert r.df == 3.0
    assert r.p == pytest.approx(2 * st.t.sf(abs(t_hand), 3), rel=1e-12)
    assert r.p == pytest.approx(0.1027281, abs=1e-6)
    assert (r.n_a, r.n_b, r.mean_a, r.mean_b) == (4, 4, 2.5, 4.0)


def test_welch_unequal_variances_by_hand():
    import scipy.stats as st  # here: its import is 1.3 CPU-s of every worker's collection

    a = np.array([1.0, 2.0, 3.0, 4.0])
    b = np.array([2.0, 4.0, 6.0, 16.0])
    # mean a = 2.5, var a = (2.25 + 0.25 + 0.25 + 2.25)/3 = 5/3
    # mean b = 7,   var b = (25 + 9 + 1 + 81)/3 = 116/3
    # se^2 = (5/3)/4 + (116/3)/4 = 0.4166667 + 9.6666667 = 10.0833333, se = 3.1754262
    # t = (2.5 - 7) / 3.1754262 = -1.4171328
    # df = se^4 / ((va/4)^2/3 + (vb/4)^2/3) = 101.6736111 / ((0.1736111 + 93.4444444)/3)
    #    = 101.6736111 / 31.2060185 = 3.2581411
    r = welch_t(a, b)
    va, vb = 5.0 / 3.0, 116.0 / 3.0
    se2 = va / 4 + vb / 4
    df_hand = se2**2 / ((va / 4) ** 2 / 3 + (vb / 4) ** 2 / 3)
    assert r.statistic_t == pytest.approx(-4.5 / math.sqrt(se2), rel=1e-12)
    assert r.statistic_t == pytest.approx(-1.4171328, abs=1e-6)
    assert r.df == pytest.approx(df_hand, rel=1e-12)
    assert r.df == pytest.approx(3.2581411, abs=1e-6)
    assert r.p == pytest.approx(2 * st.t.sf(abs(r.statistic_t), df_hand), rel=1e-10)
    # not Student's pooled test, whose df would be 6
    assert r.p != pytest.approx(st.ttest_ind(a, b, equal_var=True).pvalue)
    assert (r.sd_a, r.sd_b) == (pytest.approx(math.sqrt(va)), pytest.approx(math.sqrt(vb)))


def test_t_tests_count_censored_and_degenerate_is_nan():
    r = welch_t([400.0, 400.0, 10.0], [5.0, 6.0], censored_a=[True, True, False])
    assert (r.n_censored_a, r.n_censored_b, r.n_a, r.n_b) == (2, 0, 3, 2)
    flat = welch_t([400.0, 400.0], [400.0, 400.0])
    assert math.isnan(flat.statistic_t) and math.isnan(flat.p)
    same = paired_t([1.0, 2.0, 3.0], [2.0, 3.0, 4.0])  # every difference equal: no variance
    assert math.isnan(same.p)
    with pytest.raises(ValueError):
        paired_t([1.0, 2.0], [1.0])


def test_describe_small_array():
    import scipy.stats as st  # here: its import is 1.3 CPU-s of every worker's collection

    x = np.array([1.0, 2.0, 3.0, 4.0, 10.0])
    s = describe(x, np.random.default_rng(5), censored=[False, False, False, False, True])
    # mean = 20/5 = 4, median = 3
    # deviations -3, -2, -1, 0, 6 -> squares 9 + 4 + 1 + 0 + 36 = 50, var = 50/4 = 12.5, sd = 3.5355339
    assert (s.mean, s.median, s.n, s.n_censored) == (4.0, 3.0, 5, 1)
    assert s.sd == pytest.approx(math.sqrt(12.5), rel=1e-12)
    assert 1.0 <= s.ci_low < s.mean < s.ci_high <= 10.0
    ref = st.bootstrap(
        (x,),
        np.mean,
        n_resamples=BOOTSTRAP_RESAMPLES,
        confidence_level=CONFIDENCE,
        method="BCa",
        rng=np.random.default_rng(5),
    )
    assert (s.ci_low, s.ci_high) == (ref.confidence_interval.low, ref.confidence_interval.high)
    again = describe(x, np.random.default_rng(5))
    assert (again.ci_low, again.ci_high) == (s.ci_low, s.ci_high)  # deterministic given the generator
    assert again.n_censored == 0


def test_describe_edge_cases():
    rng = np.random.default_rng(0)
    empty = describe(np.array([]), rng)
    assert empty.n == 0 and math.isnan(empty.mean)
    one = describe([7.0], rng, censored=[True])
    assert (one.mean, one.median, one.n, one.n_censored) == (7.0, 7.0, 1, 1)
    assert math.isnan(one.sd) and math.isnan(one.ci_low)
    flat = describe([400.0, 400.0, 400.0], rng, censored=[True, True, True])
    assert (flat.ci_low, flat.ci_high, flat.sd, flat.n_censored) == (400.0, 400.0, 0.0, 3)
    with pytest.raises(ValueError):
        describe([1.0, float("inf")], rng)
    with pytest.raises(ValueError):
        describe([1.0, 2.0], rng, censored=[True])


def test_censor_at_limit_per_value_limits():
    out = censor_at_limit([1.0, 2.0, 3.0], [True, False, True], np.array([300.0, 300.0, 400.0]))
    assert out.tolist() == [300.0, 2.0, 400.0]


def test_docstring_examples():
    import doctest

    import fleet.tools.experiments.stats

    result = doctest.testmod(fleet.tools.experiments.stats)
    assert result.attempted > 0 and result.failed == 0
