"""Robustness as a probability: survival curves over the gait phase, f50 with intervals.

Where a push's outcome depends on the gait phase at onset, or sits on a chaotic boundary,
a single "largest survived force" is one sample of a random quantity. Following basin
stability (Menck et al., Nature Physics 2013), flexwalk reports instead, per condition (every
swept axis except the force and the onset phase) and push direction:

- P(walk | |F|) at every force, with Wilson 95 % intervals (statsmodels);
- a logistic GLM of walking against |F| (statsmodels, binomial family, logit link), and from
  it f50, f90 and f10: the forces (N) at which P(walk) = 0.5, 0.9, 0.1;
- a profile-likelihood 95 % interval on f50: the f50 values whose best fit (slope refit with
  f50 held) lies within chi2(1, 0.95) / 2 of the maximum log-likelihood, found by brentq;
- `f50_iso_N`, a model-free cross-check: the 0.5 crossing of the isotonic (monotone
  decreasing) regression of P(walk) on |F| (scipy), which pools non-monotone stretches;
- when walks and falls do not overlap in |F| (perfect separation, a deterministic boundary)
  the GLM has no finite slope: f50 is then the midpoint of the gap between the strongest
  all-survived force and the weakest all-fell one, and the interval is that gap (the grid's
  own resolution); `fit` says which case holds;
- with the walkers' onset phases (every sweep's estimates), the reported f50 interval takes
  the **phase as the sampling unit** (`analysis.phases`: the distribution-free interval of
  the median per-phase threshold; `interval` = "phase"), because a fragile phase stays
  fragile at every force; the profile interval, which treats every walker as independent,
  is kept as `f50_profile_ci_*`;
- every 0.5 crossing of P(walk | F) (`crossings_N`): more than one and the curve is not
  monotone, and no single f50 answers the question.

The forces are |F|; 0 N pushes count for both directions.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from pipeline.analysis.phases import crossings, phase_interval
from pipeline.axes import PHASE

LEVEL = 0.95
DIRECTIONS = {"forward": +1, "backward": -1}


def wilson(k: np.ndarray, n: np.ndarray, level: float = LEVEL) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval (lo, hi) of k successes in n trials, element-wise."""
    # deferred: loads polars, scipy, statsmodels
    from statsmodels.stats.proportion import proportion_confint

    lo, hi = proportion_confint(np.asarray(k), np.asarray(n), alpha=1 - level, method="wilson")
    return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


def directional(df: pd.DataFrame, direction: str) -> pd.DataFrame:
    """The rows of one push direction (0 N included), with `force_abs_N` = |F|."""
    sign = DIRECTIONS[direction]
    h = df[(np.sign(df.force_N) == sign) | (df.force_N == 0)]
    return h.assign(force_abs_N=h.force_N.abs())


def survival_curve(forces: np.ndarray, walk: np.ndarray) -> pd.DataFrame:
    """P(walk) per distinct force with its Wilson interval: force_N, n, walking, p, lo, hi."""
    g = pd.DataFrame({"f": forces, "w": walk.astype(int)}).groupby("f").w.agg(["size", "sum"])
    lo, hi = wilson(g["sum"].to_numpy(), g["size"].to_numpy())
    return pd.DataFrame(
        {
            "force_N": g.index.to_numpy(dtype=float),
            "n": g["size"].to_numpy(),
            "walking": g["sum"].to_numpy(),
            "p_walk": (g["sum"] / g["size"]).to_numpy(),
            "p_low": lo,
            "p_high": hi,
        }
    )


@dataclass(frozen=True)
class SurvivalFit:
    """The fitted survival curve of one condition and direction; forces in N."""

    f50_N: float
    f50_ci_low_N: float
    f50_ci_high_N: float
    f90_N: float
    f10_N: float
    f50_iso_N: float
    slope_per_N: float  # d logit P / d|F| (negative: stronger pushes fall more)
    fit: str  # "logit", "separated", "all_walk", "all_fall"
    n_walkers: int
    n_forces: int
    # the f50_ci_* above: "phase" (the onset phase as the sampling unit, `phases`), else
    # "profile" (each walker independent; or the gap, for a separated fit)
    interval: str = "profile"
    f50_profile_ci_low_N: float = math.nan  # the profile interval, kept beside
    f50_profile_ci_high_N: float = math.nan
    phase_level: float = math.nan  # the exact coverage of the phase interval
    # the coverage of f50_ci_*: the order-statistic interval's exact one, else nominal (the
    # interpolated interval's approximate, the profile's asymptotic)
    ci_level: float = LEVEL
    # with the phase as the unit: "interpolated" (`phases.median_interval`, reported from 6
    # phases on) or "order statistics" (distribution-free, kept as f50_order_ci_*)
    phase_method: str = ""
    f50_order_ci_low_N: float = math.nan
    f50_order_ci_high_N: float = math.nan
    n_phases: int = 0
    non_monotone_phases: int = 0  # phases whose outcomes are not one walk-then-fall step
    phase_resolution_N: float = math.nan  # how well the forces place the phases (N)
    crossings_N: str = ""  # every |F| at which P(walk | F) crosses 0.5, ";"-separated
    n_crossings: int = 0  # > 1: the survival curve is not monotone; f50 is not the answer

    def at(self, p: float) -> float:
        """The force (N) at which the fitted P(walk) = p (logit fits only)."""
        if self.fit != "logit":
            return math.nan
        return self.f50_N + math.log(p / (1 - p)) / self.slope_per_N


def _glm(x: np.ndarray, counts: np.ndarray, intercept: bool = True) -> tuple:
    """Binomial GLM (logit link) of `counts` (walking, fell) per distinct force on `x`:
    (coefficients, log-likelihood). Grouped counts give the same fit and likelihood ratios
    as one row per walker, at a fraction of the cost."""
    # deferred: loads polars, scipy, statsmodels
    import statsmodels.api as sm

    exog = sm.add_constant(x, has_constant="add") if intercept else x[:, None]
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        res = sm.GLM(counts, exog, family=sm.families.Binomial()).fit()
        return res.params, float(res.llf)


def isotonic_f50(forces: np.ndarray, walk: np.ndarray) -> float:
    """The 0.5 crossing (N) of the decreasing isotonic regression of walking on |F|."""
    # deferred: loads scipy
    from scipy.optimize import isotonic_regression

    c = survival_curve(forces, walk)
    fit = isotonic_regression(c.p_walk.to_numpy(), weights=c.n.to_numpy(), increasing=False).x
    f = c.force_N.to_numpy()
    below = np.flatnonzero(fit < 0.5)
    if len(below) == 0:
        return math.inf
    k = below[0]
    if k == 0:
        return -math.inf if fit[0] < 0.5 else f[0]
    a, b = fit[k - 1], fit[k]  # a >= 0.5 > b: interpolate linearly
    return float(f[k - 1] + (a - 0.5) / (a - b) * (f[k] - f[k - 1]))


def fit_survival(
    forces: np.ndarray,
    walk: np.ndarray,
    level: float = LEVEL,
    phases: np.ndarray | None = None,
) -> SurvivalFit:
    """Fit P(walk | |F|) for one condition and direction (`forces` |F| in N, `walk` bool).
    With each walker's onset phase (`phases`, two or more distinct), the f50 interval takes
    the phase as the sampling unit (`analysis.phases`); the profile interval is kept."""

    fit = _fit(forces, walk, level)
    cr = crossings(forces, walk) if len(forces) else []
    out = {**asdict(fit), "crossings_N": ";".join(f"{c:.6g}" for c in cr), "n_crossings": len(cr)}
    out["f50_profile_ci_low_N"], out["f50_profile_ci_high_N"] = fit.f50_ci_low_N, fit.f50_ci_high_N
    if (
        phases is not None
        and len(np.unique(phases)) >= 2
        and fit.fit not in ("all_walk", "all_fall")
    ):
        ph = phase_interval(forces, walk, phases, level)
        tight = math.isfinite(ph["hs_ci_low_N"]) or math.isfinite(ph["hs_ci_high_N"])
        out.update(
            f50_ci_low_N=ph["hs_ci_low_N"] if tight else ph["phase_ci_low_N"],
            f50_ci_high_N=ph["hs_ci_high_N"] if tight else ph["phase_ci_high_N"],
            f50_order_ci_low_N=ph["phase_ci_low_N"],
            f50_order_ci_high_N=ph["phase_ci_high_N"],
            phase_method="interpolated" if tight else "order statistics",
            interval="phase",
            phase_level=ph["phase_level"],
            ci_level=level if tight else ph["phase_level"],
            n_phases=ph["n_phases"],
            non_monotone_phases=ph["non_monotone_phases"],
            phase_resolution_N=ph["phase_resolution_N"],
        )
    return SurvivalFit(**out)


def _fit(forces: np.ndarray, walk: np.ndarray, level: float) -> SurvivalFit:
    # deferred: loads scipy
    from scipy.optimize import brentq
    from scipy.stats import chi2

    f = np.asarray(forces, dtype=float)
    y = np.asarray(walk, dtype=float)
    n, nf = len(f), len(np.unique(f))
    iso = isotonic_f50(f, y.astype(bool)) if n else math.nan
    nan = math.nan
    if n == 0 or y.all() or not y.any():
        kind = "all_walk" if n and y.all() else "all_fall"
        edge = f.max() if kind == "all_walk" else f.min() if n else nan
        return SurvivalFit(
            nan,
            edge if kind == "all_walk" else -math.inf,
            math.inf if kind == "all_walk" else edge,
            nan,
            nan,
            iso,
            nan,
            kind,
            n,
            nf,
        )
    if f[y == 1].max() < f[y == 0].min():  # perfect separation: a sharp boundary
        lo, hi = f[y == 1].max(), f[y == 0].min()
        return SurvivalFit((lo + hi) / 2, lo, hi, nan, nan, iso, -math.inf, "separated", n, nf)
    scale = max(np.ptp(f), 1.0)
    c = survival_curve(f, y.astype(bool))
    fu, counts = c.force_N.to_numpy(), np.c_[c.walking, c.n - c.walking].astype(float)
    x = (fu - f.mean()) / scale  # a well-conditioned design; results in N below
    (b0, b1), llf = _glm(x, counts)
    if not (np.isfinite(b1) and b1 < 0):  # no decreasing fit: report the isotonic crossing only
        return SurvivalFit(iso, nan, nan, nan, nan, iso, float(b1 / scale), "flat", n, nf)
    f50 = f.mean() - scale * b0 / b1
    crit = chi2.ppf(level, 1) / 2.0

    def drop(c0: float) -> float:  # profile: refit the slope with f50 held at c0
        return llf - _glm((fu - c0) / scale, counts, intercept=False)[1] - crit

    span = 2.0 * scale
    lo_end, hi_end = f50 - span, f50 + span
    ci_lo = brentq(drop, lo_end, f50, xtol=1e-4) if drop(lo_end) > 0 else -math.inf
    ci_hi = brentq(drop, f50, hi_end, xtol=1e-4) if drop(hi_end) > 0 else math.inf
    slope = float(b1 / scale)
    fit = SurvivalFit(float(f50), float(ci_lo), float(ci_hi), nan, nan, iso, slope, "logit", n, nf)
    return SurvivalFit(**{**asdict(fit), "f90_N": fit.at(0.9), "f10_N": fit.at(0.1)})


def by_condition(df: pd.DataFrame, by: list[str]):
    """(condition as a dict, direction, its rows with |F|) for every condition and push
    direction that has a non-zero push."""
    groups = df.groupby(by, observed=True, sort=True) if by else [((), df)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        for direction in DIRECTIONS:
            h = directional(g, direction)
            if (h.force_N != 0).any():
                yield dict(zip(by, key, strict=True)), direction, h


def survival_estimates(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """One row per condition (`by`) and direction: the `SurvivalFit` fields."""
    rows = []
    for cond, direction, h in by_condition(df, by):
        ph = h[PHASE].to_numpy() if PHASE in h else None
        fit = fit_survival(h.force_abs_N.to_numpy(), (h.outcome == "walking").to_numpy(), phases=ph)
        rows.append({**cond, "direction": direction, **asdict(fit)})
    return pd.DataFrame(rows)


def curves(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """P(walk | |F|) with Wilson intervals, per condition and direction (long form)."""
    out = [
        survival_curve(h.force_abs_N.to_numpy(), (h.outcome == "walking").to_numpy()).assign(
            direction=direction, **cond
        )
        for cond, direction, h in by_condition(df, by)
    ]
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()
