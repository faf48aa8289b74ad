"""The paper's statistics over trial metrics: descriptives, t-tests (Tables 1, 2), Wilcoxon (Tables 3, 4).

Pure functions over 1-D numpy arrays; every test statistic comes from ``scipy.stats``, nothing is
hand-written. Results are small frozen dataclasses. Values are in the unit of the metric they summarise
(the metric's name carries it: ``first_seen_s`` is in seconds, ``est_error_m`` in metres); rank sums, z,
t and p are unitless.

- ``describe``: mean, sd (ddof=1), median, n and a bootstrap 95 % confidence interval of the mean
  (``scipy.stats.bootstrap``, BCa, ``BOOTSTRAP_RESAMPLES`` resamples, with the generator passed in, so the
  interval is a pure function of the values and the generator's state).
- ``welch_t`` (``scipy.stats.ttest_ind``, ``equal_var=False``) and ``paired_t``
  (``scipy.stats.ttest_rel``): the two-sided t-tests of Tables 1 and 2 (experiment B1, section 5.3). The
  paper does not say which t-test it used; its p-values are not reproducible from its means and sds with
  an independent two-sample test, which suggests a paired one (same seeds across trial types).
- ``wilcoxon_signed_rank`` (``scipy.stats.wilcoxon``): the signed-rank test of Tables 3 and 4 (experiment
  B2, section 5.4), paired by seed, reported as the paper (SPSS) does: z, two-sided p, the sum of negative
  ranks and the sum of positive ranks.

Censoring. A trial in which the target is never seen has no time to first sighting; it enters every
statistic *at the trial's limit* (the censored value: 400 s in B2, 300 s in B1), as the paper's tables
do. ``censor_at_limit`` applies the rule. Each function takes an optional boolean mask of which values are
censored and reports their count in its result (``n_censored``, or one count per sample), so a reader
sees how much of a mean is the limit rather than a measurement. The statistics themselves treat a
censored value as an ordinary one (no survival model): that is the paper's method.

Wilcoxon conventions (matched to Tables 3 and 4):

- A comparison is "a vs b" and the difference is ``d = b - a`` (SPSS's "b - a" for the pair (a, b)). In
  Table 3 a is the coordinated team and b the uncoordinated one, in Table 4 "4 vs. 3" a is four robots
  and b three; the target is found sooner by a, so most d are positive: the *positive* rank sum is the
  large one (682 against 59 for four robots). A negative rank is a pair in which a took longer than b.
- Zero differences are dropped before ranking (Wilcoxon's method, ``zero_method="wilcox"``); n for the
  test is the number of nonzero differences. This is what the paper did: its rank sums add up to
  n(n+1)/2 with n = 38, 41, 47 of 50 in Table 3, the rest being pairs with equal times (mostly both
  censored at 400 s). ``n_zero`` counts them.
- Tied |d| get the average of their ranks (``scipy.stats.rankdata``, ``method="average"``), and the
  variance of the rank sum is corrected for ties: ``n(n+1)(2n+1)/24 - sum(t^3 - t)/48``.
- z is the normal approximation without continuity correction, from ``scipy.stats.wilcoxon(...,
  method="asymptotic", correction=False).zstatistic``: ``z = (min(R-, R+) - n(n+1)/4) / sigma``, so it
  is never positive, as in the paper. p is the two-sided p of that same approximation (the paper's
  p-values are those of its z: z = -0.942 gives p = 0.346 in Table 3). From its rank sums alone the
  untied variance gives the paper's z to within 0.001 (n = 38, R- = 59: -4.5175 against -4.518), the
  paper's |z| being the larger where its data had ties, as a tie-corrected variance makes it.

>>> rng = np.random.default_rng(0)
>>> s = describe(np.array([1.0, 2.0, 3.0, 4.0]), rng)
>>> (s.mean, round(s.sd, 4), s.median, s.n, s.n_censored)
(2.5, 1.291, 2.5, 4, 0)
>>> w = wilcoxon_signed_rank(np.array([1.0, 2, 3, 4, 5, 6]), np.array([6.0, 0, 7, 4, 8, 7]))
>>> (w.neg_rank_sum, w.pos_rank_sum, w.n_nonzero, w.n_zero)
(2.0, 13.0, 5, 1)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# scipy.stats is imported by the functions that call it: its import takes 1.3 CPU-s, which a process (or
# a test module) that imports this module without calling them need not pay

CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 9999
BOOTSTRAP_METHOD = "BCa"
WILCOXON_METHOD = "asymptotic"  # the normal approximation, as SPSS reports for the paper's n


@dataclass(frozen=True)
class Summary:
    """Descriptives of one sample; ``ci_low``/``ci_high`` bound the mean at ``CONFIDENCE``."""

    mean: float
    sd: float
    median: float
    n: int
    ci_low: float
    ci_high: float
    n_censored: int


@dataclass(frozen=True)
class TTest:
    """A two-sided t-test of a against b. For the paired test ``n_a == n_b ==`` the number of pairs."""

    test: str  # "welch_t" or "paired_t"
    statistic_t: float
    p: float
    df: float
    n_a: int
    n_b: int
    mean_a: float
    mean_b: float
    sd_a: float
    sd_b: float
    n_censored_a: int
    n_censored_b: int


@dataclass(frozen=True)
class Wilcoxon:
    """A Wilcoxon signed-rank test of ``d = b - a`` (see the module docstring for the conventions)."""

    z: float
    p: float
    neg_rank_sum: float  # ranks of pairs with b < a
    pos_rank_sum: float  # ranks of pairs with b > a
    n_pairs: int
    n_nonzero: int  # the test's n
    n_zero: int  # pairs dropped because b == a
    median_diff: float  # median of d = b - a over all pairs
    n_censored_a: int
    n_censored_b: int
    n_both_censored: int


def _as_values(values: np.ndarray | list[float], name: str = "values") -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite (censored values enter at the limit, not as inf/nan)")
    return x


def _as_mask(censored: np.ndarray | list[bool] | None, n: int, name: str = "censored") -> np.ndarray:
    if censored is None:
        return np.zeros(n, dtype=bool)
    m = np.asarray(censored, dtype=bool)
    if m.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {m.shape}")
    return m


def censor_at_limit(
    values: np.ndarray | list[float], censored: np.ndarray | list[bool], limit: np.ndarray | float
) -> np.ndarray:
    """The values with every censored one replaced by the limit (a scalar or one limit per value).

    >>> censor_at_limit(np.array([12.0, 0.0]), np.array([False, True]), 400.0).tolist()
    [12.0, 400.0]
    """
    x = np.asarray(values, dtype=float)
    m = _as_mask(censored, x.shape[0])
    return np.where(m, np.broadcast_to(np.asarray(limit, dtype=float), x.shape), x)


def describe(
    values: np.ndarray | list[float],
    rng: np.random.Generator,
    censored: np.ndarray | list[bool] | None = None,
) -> Summary:
    """Mean, sd (ddof=1), median, n and the bootstrap CI of the mean of ``values``.

    The CI is ``scipy.stats.bootstrap`` (BCa, ``BOOTSTRAP_RESAMPLES`` resamples, ``rng``). With fewer
    than two values the sd and the CI are nan; when all values are equal the CI is that value (the
    bootstrap distribution is a point). No values gives nan everywhere and n = 0.
    """
    import scipy.stats as st

    x = _as_values(values)
    m = _as_mask(censored, x.shape[0])
    n = int(x.shape[0])
    n_censored = int(m.sum())
    nan = float("nan")
    if n == 0:
        return Summary(nan, nan, nan, 0, nan, nan, 0)
    mean = float(np.mean(x))
    median = float(np.median(x))
    if n == 1:
        return Summary(mean, nan, median, 1, nan, nan, n_censored)
    sd = float(np.std(x, ddof=1))
    if np.ptp(x) == 0.0:
        lo = hi = mean
    else:
        res = st.bootstrap(
            (x,),
            np.mean,
            n_resamples=BOOTSTRAP_RESAMPLES,
            confidence_level=CONFIDENCE,
            method=BOOTSTRAP_METHOD,
            rng=rng,
        )
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return Summary(mean, sd, median, n, lo, hi, n_censored)


def _sd(x: np.ndarray) -> float:
    return float(np.std(x, ddof=1)) if x.shape[0] > 1 else float("nan")


def welch_t(
    a: np.ndarray | list[float],
    b: np.ndarray | list[float],
    censored_a: np.ndarray | list[bool] | None = None,
    censored_b: np.ndarray | list[bool] | None = None,
) -> TTest:
    """Welch's two-sided t-test of mean(a) against mean(b) (``scipy.stats.ttest_ind``, unequal variances).

    ``statistic_t`` is positive when mean(a) > mean(b); ``df`` is the Welch–Satterthwaite df. With fewer
    than two values in a sample, or no variance in either, t, p and df are nan.
    """
    import scipy.stats as st

    x, y = _as_values(a, "a"), _as_values(b, "b")
    mx, my = _as_mask(censored_a, x.shape[0], "censored_a"), _as_mask(censored_b, y.shape[0], "censored_b")
    nan = float("nan")
    t = p = df = nan
    if x.shape[0] >= 2 and y.shape[0] >= 2 and (np.ptp(x) > 0 or np.ptp(y) > 0):
        res = st.ttest_ind(x, y, equal_var=False, alternative="two-sided")
        t, p, df = float(res.statistic), float(res.pvalue), float(res.df)
    return TTest(
        "welch_t",
        t,
        p,
        df,
        int(x.shape[0]),
        int(y.shape[0]),
        float(np.mean(x)) if x.size else nan,
        float(np.mean(y)) if y.size else nan,
        _sd(x),
        _sd(y),
        int(mx.sum()),
        int(my.sum()),
    )


def _pair_arrays(
    a: np.ndarray | list[float],
    b: np.ndarray | list[float],
    censored_a: np.ndarray | list[bool] | None,
    censored_b: np.ndarray | list[bool] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    x, y = _as_values(a, "a"), _as_values(b, "b")
    if x.shape != y.shape:
        raise ValueError(f"paired samples must have equal length, got {x.shape[0]} and {y.shape[0]}")
    return (
        x,
        y,
        _as_mask(censored_a, x.shape[0], "censored_a"),
        _as_mask(censored_b, y.shape[0], "censored_b"),
    )


def paired_t(
    a: np.ndarray | list[float],
    b: np.ndarray | list[float],
    censored_a: np.ndarray | list[bool] | None = None,
    censored_b: np.ndarray | list[bool] | None = None,
) -> TTest:
    """The two-sided paired t-test of a against b, ``a[i]`` paired with ``b[i]`` (``scipy.stats.ttest_rel``).

    ``statistic_t`` is positive when a is larger on average; df = n - 1. With fewer than two pairs, or
    all differences equal, t, p and df are nan.
    """
    import scipy.stats as st

    x, y, mx, my = _pair_arrays(a, b, censored_a, censored_b)
    nan = float("nan")
    t = p = df = nan
    n = int(x.shape[0])
    if n >= 2 and np.ptp(x - y) > 0:
        res = st.ttest_rel(x, y, alternative="two-sided")
        t, p, df = float(res.statistic), float(res.pvalue), float(res.df)
    return TTest(
        "paired_t",
        t,
        p,
        df,
        n,
        n,
        float(np.mean(x)) if n else nan,
        float(np.mean(y)) if n else nan,
        _sd(x),
        _sd(y),
        int(mx.sum()),
        int(my.sum()),
    )


def wilcoxon_signed_rank(
    a: np.ndarray | list[float],
    b: np.ndarray | list[float],
    censored_a: np.ndarray | list[bool] | None = None,
    censored_b: np.ndarray | list[bool] | None = None,
) -> Wilcoxon:
    """The Wilcoxon signed-rank test of ``d = b - a``, ``a[i]`` paired with ``b[i]`` (same seed).

    Zero differences are dropped; the rank sums are over ``scipy.stats.rankdata(|d|)`` (average ranks for
    ties); z and the two-sided p are ``scipy.stats.wilcoxon(d, zero_method="wilcox", method="asymptotic",
    correction=False)`` (normal approximation, tie-corrected variance, z <= 0). With no nonzero
    difference z and p are nan.
    """
    import scipy.stats as st

    x, y, mx, my = _pair_arrays(a, b, censored_a, censored_b)
    d = y - x
    nonzero = d[d != 0.0]
    ranks = st.rankdata(np.abs(nonzero), method="average")
    neg = float(ranks[nonzero < 0].sum())
    pos = float(ranks[nonzero > 0].sum())
    z = p = float("nan")
    if nonzero.size > 0:
        res = st.wilcoxon(
            nonzero,
            zero_method="wilcox",
            correction=False,
            alternative="two-sided",
            method=WILCOXON_METHOD,
        )
        z, p = float(res.zstatistic), float(res.pvalue)
    return Wilcoxon(
        z,
        p,
        neg,
        pos,
        int(d.size),
        int(nonzero.size),
        int(d.size - nonzero.size),
        float(np.median(d)) if d.size else float("nan"),
        int(mx.sum()),
        int(my.sum()),
        int((mx & my).sum()),
    )


def wilcoxon_n_from_rank_sums(neg_rank_sum: float, pos_rank_sum: float) -> int:
    """The number of nonzero differences behind two rank sums: R- + R+ = n(n+1)/2.

    The paper prints rank sums but no n; this recovers it (Table 3, four robots: 59 + 682 -> 38).

    >>> wilcoxon_n_from_rank_sums(59.0, 682.0)
    38
    """
    total = neg_rank_sum + pos_rank_sum
    n = round((np.sqrt(8.0 * total + 1.0) - 1.0) / 2.0)
    if abs(n * (n + 1) / 2.0 - total) > 1e-9:
        raise ValueError(f"{total} is not a triangular number n(n+1)/2")
    return int(n)
