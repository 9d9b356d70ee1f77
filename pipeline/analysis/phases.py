"""The onset phase as the sampling unit of f50, and survival curves that are not monotone.

Outcomes at one onset phase are correlated across forces: a fragile phase stays fragile at
every force. Treating each walker as an independent Bernoulli draw (the profile interval of
the pooled logistic fit) then claims far more than the data hold. Here each phase is one
sample:

- **Per phase, a threshold bracket.** With the walkers of one phase sorted by |F|, ``lo``
  is the strongest force it walks at below its first fall and ``hi`` the weakest it falls
  at above its last walk: it walks at every force up to lo and falls at every force from hi,
  and any threshold of that phase lies in [lo, hi]. A monotone phase's bracket is one grid
  gap; a non-monotone one (it walks again above a fall) spans its whole mixed stretch. A
  phase that walks at every force has hi = inf; one that falls at the weakest, lo = -inf.
- **f50 is the median threshold over phases**: P(walk | F) over phases is the fraction of
  phases whose threshold exceeds F, so it is 0.5 at their median (also what the pooled
  logistic f50 estimates).
- **Its interval is distribution-free**: the order statistics (t_(k), t_(n+1-k)) cover the
  median with probability 1 - 2 P(Bin(n, 1/2) <= k - 1), for any continuous threshold
  distribution. k is the largest with that coverage >= the level; each end takes its
  bracket's outer edge, so the grid's resolution is inside the interval. With fewer than 6
  phases no k reaches 95 %; the interval is then the full range and `phase_level` says what
  it covers.

- **The reported interval removes the discreteness** (`median_interval`): the
  Hettmansperger–Sheather interval interpolates between the two order statistics whose
  exact coverages straddle the level (for 16 phases, between 97.9 % and 92.3 %), on the same
  outer bracket edges. Its coverage is approximately the level instead of above it
  (`scripts/f50_interval_study.py` gives it per synthetic design); the order-statistic
  interval is kept beside it. Below 6 phases, where no order statistic reaches the level,
  only the order-statistic interval is given.

What the interval means depends on how the phases were chosen. For phases drawn at random
from the gait cycle (`sampling = "random"`), it is a confidence interval for the median
threshold over the whole cycle. For evenly spaced phases (the grids of the shipped configs)
the phases are a systematic sample of the cycle: the interval is then what a random sample of
that size would give, and is conservative where the threshold varies smoothly with the phase.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd


def phase_brackets(forces: np.ndarray, walk: np.ndarray, phases: np.ndarray) -> pd.DataFrame:
    """Per onset phase: the bracket [lo_N, hi_N] outside which its outcome is certain (it
    walks at every force up to lo, falls at every force from hi), and whether the phase is
    non-monotone (``errors``: walkers inside the bracket that break one walk-then-fall step).
    lo is the strongest walking force below the first fall (-inf: it falls at the weakest),
    hi the weakest falling force above the last walk (inf: it walks at the strongest)."""
    d = pd.DataFrame({"f": np.asarray(forces, float), "w": np.asarray(walk, bool)})
    d["phase"] = np.asarray(phases, float)
    rows = []
    for ph, g in d.groupby("phase", sort=True):
        c = g.groupby("f").w.agg(["sum", "size"]).sort_index()
        f = c.index.to_numpy()
        all_walk = (c["sum"] == c["size"]).to_numpy()
        any_walk = (c["sum"] > 0).to_numpy()
        fall_at = np.flatnonzero(~all_walk)
        walk_at = np.flatnonzero(any_walk)
        first_fall = fall_at[0] if len(fall_at) else len(f)
        last_walk = walk_at[-1] if len(walk_at) else -1
        lo = f[first_fall - 1] if first_fall > 0 else -math.inf
        hi = f[last_walk + 1] if last_walk + 1 < len(f) else math.inf
        # the fewest walkers to flip for one walk-then-fall step
        walks, falls = c["sum"].to_numpy(), (c["size"] - c["sum"]).to_numpy()
        err = np.r_[0, np.cumsum(falls)] + np.r_[walks.sum(), walks.sum() - np.cumsum(walks)]
        rows.append({"phase": ph, "lo_N": lo, "hi_N": hi, "errors": int(err.min())})
    return pd.DataFrame(rows)


def median_order_k(n: int, level: float = 0.95) -> tuple[int, float]:
    """(k, coverage): the largest k with P(t_(k) <= median <= t_(n+1-k)) >= level, and that
    coverage; k = 1 (the full range) when no k reaches the level."""
    # deferred: loads scipy
    from scipy.stats import binom

    k, cover = 1, 1 - 2 * binom.cdf(0, n, 0.5)
    for j in range(1, n // 2 + 1):
        c = 1 - 2 * binom.cdf(j - 1, n, 0.5)
        if c >= level:
            k, cover = j, c
    return k, float(cover)


def median_interval(brackets: pd.DataFrame, level: float = 0.95) -> tuple[float, float]:
    """The Hettmansperger–Sheather interval (N) of the median threshold from per-phase
    `brackets` (`phase_brackets`): the lower end interpolated between the order statistics
    d and d + 1 of the brackets' lower edges, the upper end between n + 1 - d and n - d of
    their upper edges, with the weight that brings the coverage to the level (d: the
    largest order whose exact coverage reaches it). The outer edges keep the grid's
    censoring inside, as `phase_interval` does: where every phase's threshold lies in one
    grid gap no interval is narrower than that gap. (nan, nan) below 6 phases (no order
    statistic reaches 95 %: `phase_interval` covers those)."""
    # deferred: loads scipy
    from scipy.stats import binom

    lo = np.sort(brackets.lo_N.to_numpy(float))
    hi = np.sort(brackets.hi_N.to_numpy(float))
    n = len(lo)
    d, cover = median_order_k(n, level)
    if cover < level:
        return (math.nan, math.nan)
    nxt = 1 - 2 * binom.cdf(d, n, 0.5)  # the coverage one order statistic further in
    i = (cover - level) / (cover - nxt) if d < n // 2 else 0.0
    lam = (n - d) * i / (d + (n - 2 * d) * i) if i > 0 else 0.0

    def end(x: np.ndarray, outer: int, inner: int) -> float:
        return float(x[outer] if lam == 0 else (1 - lam) * x[outer] + lam * x[inner])

    return end(lo, d - 1, d), end(hi, n - d, n - d - 1)


def phase_interval(
    forces: np.ndarray, walk: np.ndarray, phases: np.ndarray, level: float = 0.95
) -> dict:
    """The f50 intervals with the phase as the sampling unit: the distribution-free one
    (phase_ci_low_N, phase_ci_high_N, phase_level: its exact coverage), the interpolated one
    (hs_ci_low_N, hs_ci_high_N: `median_interval`, NaN below 6 phases), n_phases and
    non_monotone_phases (phases whose outcomes are not one walk-then-fall step)."""
    b = phase_brackets(forces, walk, phases)
    n = len(b)
    k, cover = median_order_k(n, level)
    lo = np.sort(b.lo_N.to_numpy())
    hi = np.sort(b.hi_N.to_numpy())
    ci_lo, ci_hi = float(lo[k - 1]), float(hi[n - k])
    # every bracket that reaches into the interval, one straddling an end included: where
    # such a phase's threshold lies inside its bracket moves that end
    inside = b[(b.hi_N > ci_lo) & (b.lo_N < ci_hi)]
    width = (inside.hi_N - inside.lo_N).to_numpy()
    width = width[np.isfinite(width)]
    hs_lo, hs_hi = median_interval(b, level)
    return {
        "phase_ci_low_N": ci_lo,
        "phase_ci_high_N": ci_hi,
        "phase_level": cover,
        "hs_ci_low_N": hs_lo,
        "hs_ci_high_N": hs_hi,
        "n_phases": n,
        "non_monotone_phases": int((b.errors > 0).sum()),
        # half the widest bracket reaching into the interval: how well the force grid places
        # the phases that set it (more forces narrow this, never the spread over phases)
        "phase_resolution_N": float(width.max() / 2) if len(width) else math.inf,
    }


def crossings(forces: np.ndarray, walk: np.ndarray) -> list[float]:
    """Every |F| (N) at which P(walk | F), over the walkers at each force, crosses 0.5,
    linearly interpolated between neighbouring forces; a force with P exactly 0.5 that the
    curve passes through counts once. More than one: the curve is not monotone."""
    d = pd.DataFrame({"f": np.asarray(forces, float), "w": np.asarray(walk, float)})
    p = d.groupby("f").w.mean().sort_index()
    f, s = p.index.to_numpy(), np.sign(p.to_numpy() - 0.5)
    out = []
    last = None  # index of the last force off 0.5
    for i in range(len(f)):
        if s[i] == 0:
            continue
        if last is not None and s[i] != s[last]:
            if i - last > 1:  # passed through 0.5 at the forces between
                out.append(float(np.mean(f[last + 1 : i])))
            else:
                a, b = p.iloc[last] - 0.5, p.iloc[i] - 0.5
                out.append(float(f[last] + a / (a - b) * (f[i] - f[last])))
        last = i
    return out
