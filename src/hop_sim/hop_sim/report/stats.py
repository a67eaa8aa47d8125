"""The paper's statistics (§2.2, eqs. 22-30), on plain sequences of numbers.

- Per group (terrain): mean, standard deviation (sample, ddof = 1, as eq. 25's ``(W_i - 1) e_i^2``
  implies) and the *range without outliers*: max - min of the values inside Tukey's fences
  ``[Q1 - 1.5 IQR, Q3 + 1.5 IQR]`` (quartiles by linear interpolation, numpy's default), which
  is also the span of the box plots' whiskers (matplotlib's ``whis=1.5``).
- One-way ANOVA across groups: F and p from ``scipy.stats.f_oneway``; the sums of squares
  ``SS_b = sum_i W_i (o_i - o)^2`` (eq. 22) and ``SS_w = sum_i sum_j (o_ij - o_i)^2`` (eq. 23) from
  the data, and the effect size ``eta^2 = SS_b / (SS_b + SS_w)`` (eq. 29).
- ANOVA from summary statistics (``anova_from_summary``): the paper's own arithmetic, eqs.
  22-28, from group means, standard deviations and sizes alone (``SS_w = sum_i (W_i - 1) e_i^2``,
  eq. 25). From its Table 2 it gives F = 31.1 and eta^2 = 0.208, as the paper states.
- ``proportional_fit``: the least-squares ``y = k x`` through the origin (eq. 30's v_h = k beta)
  and ``R^2 = 1 - SS_res / SS_tot`` with ``SS_tot`` about the mean of y.
- ``arccot_deg``: the take-off angle law theta_h = arccot(mu) of eq. 21, in degrees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

TUKEY_K = 1.5


def tukey_fences(values: Sequence[float], k: float = TUKEY_K) -> tuple[float, float]:
    q1, q3 = np.percentile(np.asarray(values, dtype=float), [25.0, 75.0])
    return float(q1 - k * (q3 - q1)), float(q3 + k * (q3 - q1))


@dataclass(frozen=True)
class GroupStats:
    label: str
    n: int
    mean: float
    std: float
    range_without_outliers: float
    low_fence: float
    high_fence: float
    outliers: int


def group_stats(label: str, values: Sequence[float]) -> GroupStats:
    v = np.asarray(values, dtype=float)
    lo, hi = tukey_fences(v)
    inside = v[(v >= lo) & (v <= hi)]
    return GroupStats(label=label, n=len(v), mean=float(v.mean()), std=float(v.std(ddof=1)) if len(v) > 1 else math.nan,
                      range_without_outliers=float(inside.max() - inside.min()), low_fence=lo, high_fence=hi,
                      outliers=int(len(v) - len(inside)))


@dataclass(frozen=True)
class Anova:
    """One-way ANOVA: Q groups, b values in all (eq. 24), the sums and mean squares of eqs.
    22-27, F (eq. 28), p = P(F(Q - 1, b - Q) > F) and eta^2 (eq. 29)."""

    groups: int
    n_total: int
    grand_mean: float
    ss_b: float
    ss_w: float
    df_b: int
    df_w: int
    ms_b: float
    ms_w: float
    f: float
    p: float
    eta2: float


def _anova(means: np.ndarray, counts: np.ndarray, ss_w: float, f_p: tuple[float, float] | None = None) -> Anova:
    b, q = int(counts.sum()), len(means)
    grand = float((counts * means).sum() / b)
    ss_b = float((counts * (means - grand) ** 2).sum())
    df_b, df_w = q - 1, b - q
    ms_b, ms_w = ss_b / df_b, ss_w / df_w
    if f_p is None:
        f = ms_b / ms_w if ms_w > 0 else math.nan
        f_p = (f, float(stats.f.sf(f, df_b, df_w)) if math.isfinite(f) else math.nan)
    total = ss_b + ss_w
    return Anova(groups=q, n_total=b, grand_mean=grand, ss_b=ss_b, ss_w=ss_w, df_b=df_b, df_w=df_w, ms_b=ms_b,
                 ms_w=ms_w, f=float(f_p[0]), p=float(f_p[1]), eta2=ss_b / total if total > 0 else math.nan)


def anova_from_summary(means: Sequence[float], stds: Sequence[float], counts: Sequence[int]) -> Anova:
    """Eqs. 22-28 from group means, sample standard deviations and sizes (the paper's route from
    its Table 2): ``SS_w = sum (W_i - 1) e_i^2`` (eq. 25)."""
    m, s, w = (np.asarray(a, dtype=float) for a in (means, stds, counts))
    return _anova(m, w, float(((w - 1.0) * s**2).sum()))


def one_way_anova(groups: Sequence[Sequence[float]]) -> Anova:
    """ANOVA of raw groups: F and p by ``scipy.stats.f_oneway``, sums of squares from the data."""
    arrays = [np.asarray(g, dtype=float) for g in groups]
    means = np.array([a.mean() for a in arrays])
    ss_w = float(sum(((a - a.mean()) ** 2).sum() for a in arrays))
    if ss_w > 0:
        result = stats.f_oneway(*arrays)
        f_p = (float(result.statistic), float(result.pvalue))
    else:
        f_p = (math.nan, math.nan)  # no spread within any group: F is undefined
    return _anova(means, np.array([len(a) for a in arrays], dtype=float), ss_w, f_p)


def proportional_fit(x: Sequence[float], y: Sequence[float]) -> tuple[float, float]:
    """``k`` of the least-squares ``y = k x`` and its ``R^2`` (about the mean of y)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    k = float((x * y).sum() / (x * x).sum())
    ss_tot = float(((y - y.mean()) ** 2).sum())
    return k, (1.0 - float(((y - k * x) ** 2).sum()) / ss_tot) if ss_tot > 0 else math.nan


def strictly_monotonic(values: Sequence[float]) -> bool:
    d = np.diff(np.asarray(values, dtype=float))
    return len(d) > 0 and (bool(np.all(d > 0)) or bool(np.all(d < 0)))


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation, nan where it is undefined (a constant series)."""
    if len(x) < 3 or np.ptp(np.asarray(y, dtype=float)) == 0 or np.ptp(np.asarray(x, dtype=float)) == 0:
        return math.nan
    return float(stats.spearmanr(x, y).statistic)


def arccot_deg(mu: float | np.ndarray) -> float | np.ndarray:
    """arccot(mu) in degrees, the sliding take-off angle of eq. 21."""
    return np.degrees(np.arctan2(1.0, mu))

