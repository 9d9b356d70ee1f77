"""Metastability on rough ground: the mean first-passage time in steps (Byl & Tedrake 2009).

A walker on random ground eventually falls; how many steps it takes on average, its mean
first-passage time (MFPT), is its robustness. Each walker contributes its `steps_to_fall`
(its steps on the rough ground before the fall, a stumble counted once: docs/SCHEMA.md)
and whether it fell; a walker still walking at the
horizon is right-censored there.

- **Geometric model.** If every step fails with the same probability p, the censored
  maximum-likelihood estimate is p = falls / steps (all walkers' steps summed) and the
  MFPT is 1 / p steps. Its interval here resamples the sampling unit, the terrain seed
  (with the onset phases of one seed kept together): a cluster bootstrap of falls / steps
  over seeds, percentile, `N_BOOT` resamples from a fixed generator; below `EXACT_BELOW`
  falls the exact interval is reported instead (one-sided with none). The model's own
  exact interval (Garwood's chi-square interval for a rate, steps as exposure), which
  treats every step as independent, is kept beside it as ``mfpt_exact_ci_*``.
- **Kaplan–Meier.** statsmodels' `SurvfuncRight` gives the model-free survival over steps
  (the figure) and its median, where it falls below 0.5.

All step counts are in steps (`steps_to_fall`'s).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.axes import PHASE, sampling_units

LEVEL = 0.95
N_BOOT = 2000
# below this many falls the seed bootstrap resamples too few to bound anything (1 fall gave
# [3,112, inf] against the exact [1,695, 373,058]): the exact interval is reported instead
EXACT_BELOW = 10
SEED = 20090901  # the bootstrap's generator (fixed: the table is reproducible)


def geometric_mfpt(steps: np.ndarray, fell: np.ndarray) -> float:
    """MFPT (steps) of censored geometric data: total steps over falls (inf: no fall)."""
    steps = np.asarray(steps, dtype=float)
    n_fall = int(np.sum(fell))
    return float(steps.sum() / n_fall) if n_fall else float("inf")


def exact_interval(steps: np.ndarray, fell: np.ndarray, level: float = LEVEL) -> tuple:
    """Garwood's interval for the MFPT under the geometric (constant-rate) model: the
    chi-square interval of a Poisson count of falls over the steps as exposure. With no
    fall it is one-sided, [2 T / chi2(level; 2), inf]: the walkers' T steps bound the MFPT
    from below only."""
    # deferred: loads scipy
    from scipy.stats import chi2

    total, d = float(np.sum(steps)), int(np.sum(fell))
    if d == 0:
        return (2.0 * total / chi2.ppf(level, 2), float("inf"))
    a = 1.0 - level
    rate_lo = chi2.ppf(a / 2, 2 * d) / (2 * total) if d else 0.0
    rate_hi = chi2.ppf(1 - a / 2, 2 * d + 2) / (2 * total)
    return (1.0 / rate_hi, 1.0 / rate_lo if rate_lo > 0 else float("inf"))


def seed_bootstrap(
    steps: np.ndarray, fell: np.ndarray, seeds: np.ndarray, level: float = LEVEL
) -> tuple:
    """Percentile interval of the MFPT over a cluster bootstrap of terrain seeds."""
    steps, fell = np.asarray(steps, dtype=float), np.asarray(fell, dtype=float)
    u, which = np.unique(np.asarray(seeds), return_inverse=True)
    if len(u) < 2:
        return (float("nan"), float("nan"))
    s_by = np.bincount(which, weights=steps, minlength=len(u))
    f_by = np.bincount(which, weights=fell, minlength=len(u))
    rng = np.random.default_rng(SEED)
    pick = rng.integers(0, len(u), size=(N_BOOT, len(u)))
    tot_s, tot_f = s_by[pick].sum(axis=1), f_by[pick].sum(axis=1)
    with np.errstate(divide="ignore"):
        m = np.where(tot_f > 0, tot_s / np.maximum(tot_f, 1e-300), np.inf)
    a = 1.0 - level
    with np.errstate(invalid="ignore"):  # resamples without a fall: an MFPT of inf
        lo, hi = float(np.quantile(m, a / 2)), float(np.quantile(m, 1 - a / 2))
    # interpolating between two infinite resamples gives NaN: the bound is infinite
    return (np.inf if np.isnan(lo) else lo, np.inf if np.isnan(hi) else hi)


def km_curve(steps: np.ndarray, fell: np.ndarray) -> pd.DataFrame:
    """Kaplan–Meier survival over steps (statsmodels `SurvfuncRight`): columns steps,
    survival, ci_low, ci_high (log-log 95 % pointwise)."""
    # deferred: loads polars, scipy, statsmodels
    from statsmodels.duration.survfunc import SurvfuncRight

    if not np.any(fell):
        return pd.DataFrame(
            {"steps": [0.0, float(np.max(steps))], "survival": 1.0, "ci_low": 1.0, "ci_high": 1.0}
        )
    sf = SurvfuncRight(np.asarray(steps, float), np.asarray(fell, float))
    lo, hi = _pointwise(sf)
    return pd.DataFrame(
        {"steps": sf.surv_times, "survival": sf.surv_prob, "ci_low": lo, "ci_high": hi}
    )


def km_median(steps: np.ndarray, fell: np.ndarray) -> tuple[float, float, float]:
    """The Kaplan–Meier median (steps) with its 95 % interval: statsmodels'
    `SurvfuncRight.quantile(0.5)` and `quantile_ci(0.5)` (Brookmeyer–Crowley, cloglog);
    NaN where survival never falls below one half, and an unbounded end as inf."""
    # deferred: loads polars, scipy, statsmodels
    from statsmodels.duration.survfunc import SurvfuncRight

    if not np.any(fell):
        return (float("nan"),) * 3
    sf = SurvfuncRight(np.asarray(steps, float), np.asarray(fell, float))
    lo, hi = sf.quantile_ci(0.5)
    med = float(sf.quantile(0.5))
    if med != med:
        return (med, float("nan"), float("nan"))
    return med, float(lo), float(np.inf if hi is None or hi != hi else hi)


def _pointwise(sf) -> tuple[np.ndarray, np.ndarray]:
    """Log-log pointwise 95 % band of a `SurvfuncRight` from its Greenwood errors."""
    s, se = np.asarray(sf.surv_prob), np.asarray(sf.surv_prob_se)
    with np.errstate(divide="ignore", invalid="ignore"):
        ls = np.log(s)
        w = 1.96 * se / (s * np.abs(ls))
        lo = np.where((s > 0) & (s < 1), s ** np.exp(w), s)
        hi = np.where((s > 0) & (s < 1), s ** np.exp(-w), s)
    return lo, hi


def mfpt_row(steps: np.ndarray, fell: np.ndarray, seeds: np.ndarray) -> dict:
    """One condition's MFPT estimates (steps): the geometric MLE with its reported interval
    (the seed bootstrap from `EXACT_BELOW` falls on, below that the exact interval, which
    `mfpt_ci_method` names), both intervals apart, the Kaplan–Meier median, the counts."""
    steps, fell = np.asarray(steps, dtype=float), np.asarray(fell, dtype=bool)
    blo, bhi = seed_bootstrap(steps, fell, seeds)
    elo, ehi = exact_interval(steps, fell)
    few = int(fell.sum()) < EXACT_BELOW
    lo, hi = (elo, ehi) if few else (blo, bhi)
    med, med_lo, med_hi = km_median(steps, fell)
    return {
        "mfpt_steps": geometric_mfpt(steps, fell),
        "mfpt_ci_low_steps": lo,
        "mfpt_ci_high_steps": hi,
        "mfpt_ci_method": "exact (few falls)" if few else "seed bootstrap",
        "mfpt_boot_ci_low_steps": blo,
        "mfpt_boot_ci_high_steps": bhi,
        "mfpt_exact_ci_low_steps": elo,
        "mfpt_exact_ci_high_steps": ehi,
        "km_median_steps": med,
        "km_median_ci_low_steps": med_lo,
        "km_median_ci_high_steps": med_hi,
        "n_walkers": int(len(steps)),
        "n_seeds": int(len(np.unique(seeds))),
        "n_falls": int(fell.sum()),
        "censored_fraction": float(1.0 - fell.mean()) if len(fell) else float("nan"),
    }


def ended(outcome: pd.Series) -> np.ndarray:
    """A first passage: any outcome but walking (a fall, a stop, a diverged run). The one
    rule of every analysis: a walker that is not walking at the end has failed, as a push's
    survival counts it (`outcome == "walking"`); only a walker still walking is censored."""
    return (outcome.astype(str) != "walking").to_numpy()


def mfpt_table(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Per condition `by` (which should include the ground's roughness): `mfpt_row` over
    its walkers, pooling only the sampling units (terrain seeds and onset phases); the
    bootstrap resamples the terrain seeds."""

    (seed,) = [c for c in sampling_units() if c != PHASE]  # the terrain seed
    rows = []
    for key, g in df.groupby(by, observed=True, sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        seeds = g[seed].to_numpy() if seed in g else np.zeros(len(g))
        rows.append(
            {
                **dict(zip(by, key, strict=True)),
                **mfpt_row(g.steps_to_fall, ended(g.outcome), seeds),
            }
        )
    return pd.DataFrame(rows)


__all__ = [
    "exact_interval",
    "ended",
    "geometric_mfpt",
    "km_curve",
    "mfpt_row",
    "mfpt_table",
    "seed_bootstrap",
]
