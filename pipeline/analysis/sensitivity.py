"""Global sensitivity analysis (SALib): which constants an output depends on.

- **Morris** (elementary effects, Morris 1991; μ* of Campolongo et al. 2007): `samples`
  trajectories of k + 1 points through a `levels`-level grid of the factors' ranges; per
  factor and output μ* (the mean absolute effect: how much it matters), σ (their spread:
  interaction or non-linearity) and μ (signed), with a bootstrap interval on μ*.
- **Sobol'** (Saltelli 2002 sampling): first-order S1 and total ST indices, each with its
  bootstrap interval.

A sample point whose output is undefined (NaN: an output of a point that does not walk)
cannot enter either method as a number. Morris then uses every elementary effect whose two
points are both defined, and says how many effects each factor kept; Saltelli's Sobol'
estimator needs every point of its design, so for such an output the first-order index comes
from the defined points alone (RBD-FAST, a given-data estimator; no ST), and `estimator`
says which.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

METHODS = ("morris", "sobol")
COLUMNS = {  # each method's index columns, in sensitivity.csv's order
    "morris": ("n_effects", "mu_star", "mu_star_ci_low", "mu_star_ci_high", "sigma", "mu"),
    "sobol": ("estimator", "S1", "S1_ci_low", "S1_ci_high", "ST", "ST_ci_low", "ST_ci_high"),
}
LEVEL = 0.95  # the bootstrap intervals' level
N_BOOT = 1000  # bootstrap resamples
MIN_EFFECTS = 3  # fewer elementary effects of a factor give it no index (and no interval)


@dataclass(frozen=True)
class Design:
    """The factors and how they are sampled: `names` (params.* / weights.* axes), their
    `bounds` ((low, high), the axis's unit), the method, its sample size (Morris: the
    trajectories; Sobol': the base N, N (2k + 2) points), Morris's grid levels, the seed."""

    names: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]
    method: str = "morris"
    samples: int = 10
    levels: int = 4
    seed: int = 1

    @property
    def problem(self) -> dict:
        return {
            "num_vars": len(self.names),
            "names": list(self.names),
            "bounds": [list(b) for b in self.bounds],
        }


def sample(d: Design) -> np.ndarray:
    """The sample points (n, k) of design `d`, deterministic in its seed."""
    # deferred: loads SALib
    from SALib.sample import morris, sobol

    if d.method == "morris":
        return morris.sample(d.problem, d.samples, num_levels=d.levels, seed=d.seed)
    return sobol.sample(d.problem, d.samples, calc_second_order=False, seed=d.seed)


def elementary_effects(d: Design, x: np.ndarray, y: np.ndarray) -> list[np.ndarray]:
    """Per factor, its elementary effects: along each trajectory, the change of `y` between
    the two points that differ in that factor alone, over that change in the factor's unit
    range. An effect whose two points are not both defined (NaN) is left out."""
    k = len(d.names)
    lo, hi = np.array(d.bounds, dtype=float).T
    xt, yt = x.reshape(-1, k + 1, k), y.reshape(-1, k + 1)
    out: list[list[float]] = [[] for _ in range(k)]
    for xs, ys in zip(xt, yt, strict=True):
        for j in range(k):
            i = int(np.argmax(np.abs(xs[j + 1] - xs[j])))  # the one factor that moved
            dx = (xs[j + 1, i] - xs[j, i]) / (hi[i] - lo[i])
            if np.isfinite(ys[j]) and np.isfinite(ys[j + 1]) and dx != 0:
                out[i].append((ys[j + 1] - ys[j]) / dx)
    return [np.asarray(e) for e in out]


def _morris_pairs(d: Design, x: np.ndarray, y: np.ndarray) -> dict:
    """Morris indices from every elementary effect whose two points are defined (an output
    with undefined points): mu, mu*, sigma, and mu*'s bootstrap interval over the effects
    (SALib's normal-theory interval: N_BOOT resamples, the seed's generator)."""
    # deferred: loads scipy
    from scipy.stats import norm

    rng = np.random.default_rng(d.seed)
    ee = elementary_effects(d, x, y)
    out: dict = {"n_used": int(min(len(e) for e in ee)), "n_of": len(y) // (len(d.names) + 1)}
    for name, e in zip(d.names, ee, strict=True):
        if len(e) < MIN_EFFECTS:
            out[name] = {"n_effects": len(e)}
            continue
        boot = np.abs(e[rng.integers(0, len(e), (N_BOOT, len(e)))]).mean(axis=1)
        half = float(norm.ppf(0.5 + LEVEL / 2) * boot.std(ddof=1))
        ms = float(np.abs(e).mean())
        out[name] = {
            "n_effects": len(e),
            "mu": float(e.mean()),
            "mu_star": ms,
            "mu_star_ci_low": max(0.0, ms - half),
            "mu_star_ci_high": ms + half,
            "sigma": float(e.std(ddof=1)),
        }
    return out


def _morris(d: Design, x: np.ndarray, y: np.ndarray) -> dict:
    """Morris indices of one output: SALib's where every point is defined; else from the
    elementary effects whose two points are (`_morris_pairs`; n_used then counts the
    fewest effects any factor kept, of one per trajectory)."""
    # deferred: loads SALib
    from SALib.analyze import morris

    k = len(d.names)
    traj = y.reshape(-1, k + 1)
    if not np.isfinite(traj).all():
        return _morris_pairs(d, x, y)
    out: dict[str, Any] = {"n_used": len(traj), "n_of": len(traj)}
    r = morris.analyze(
        d.problem,
        x,
        y,
        num_resamples=N_BOOT,
        conf_level=LEVEL,
        num_levels=d.levels,
        seed=d.seed,
    )
    for i in range(k):
        out[d.names[i]] = {
            "n_effects": len(traj),
            "mu": float(r["mu"][i]),
            "mu_star": float(r["mu_star"][i]),
            # SALib's interval is symmetric; mu* is a mean of absolute values, never below 0
            "mu_star_ci_low": max(0.0, float(r["mu_star"][i] - r["mu_star_conf"][i])),
            "mu_star_ci_high": float(r["mu_star"][i] + r["mu_star_conf"][i]),
            "sigma": float(r["sigma"][i]),
        }
    return out


def _given_data(d: Design, x: np.ndarray, y: np.ndarray) -> dict:
    """First-order indices from the defined points alone (an output with undefined points,
    where Saltelli's estimator needs the whole design): SALib's RBD-FAST, a given-data
    estimator that takes any sample; ST is not estimated."""
    # deferred: loads SALib
    from SALib.analyze import rbd_fast

    ok = np.isfinite(y)
    out: dict[str, Any] = {"n_used": int(ok.sum()), "n_of": len(y)}
    if ok.sum() < 10 * len(d.names):  # too few points for a first-order index each
        return out
    r = rbd_fast.analyze(
        d.problem, x[ok], y[ok], num_resamples=N_BOOT, conf_level=LEVEL, seed=d.seed
    )
    for i, name in enumerate(d.names):
        s1, c = float(r["S1"][i]), float(r["S1_conf"][i])
        out[name] = {
            "estimator": "rbd-fast (defined points)",
            "S1": s1,
            "S1_ci_low": s1 - c,
            "S1_ci_high": s1 + c,
        }
    return out


def _sobol(d: Design, x: np.ndarray, y: np.ndarray) -> dict:
    """Sobol' S1 and ST of one output; where a point is undefined, S1 from the defined
    points (`_given_data`)."""
    # deferred: loads SALib
    from SALib.analyze import sobol

    out: dict[str, Any] = {"n_used": int(np.isfinite(y).sum()), "n_of": len(y)}
    if not np.isfinite(y).all():
        return _given_data(d, x, y)
    r = sobol.analyze(
        d.problem, y, calc_second_order=False, num_resamples=N_BOOT, conf_level=LEVEL, seed=d.seed
    )
    for i, name in enumerate(d.names):
        out[name] = {
            "estimator": "sobol",
            "S1": float(r["S1"][i]),
            "S1_ci_low": float(r["S1"][i] - r["S1_conf"][i]),
            "S1_ci_high": float(r["S1"][i] + r["S1_conf"][i]),
            "ST": float(r["ST"][i]),
            "ST_ci_low": float(r["ST"][i] - r["ST_conf"][i]),
            "ST_ci_high": float(r["ST"][i] + r["ST_conf"][i]),
        }
    return out


def indices(d: Design, x: np.ndarray, outputs: pd.DataFrame) -> pd.DataFrame:
    """One tidy row per output and factor: the method's indices with their intervals, and
    how many trajectories (Morris) or points (Sobol') entered (n_used of n_of). `outputs`
    has one column per output, one row per sample point of `x`, in order."""
    rows = []
    for col in outputs.columns:
        y = outputs[col].to_numpy(dtype=float)
        got = _morris(d, x, y) if d.method == "morris" else _sobol(d, x, y)
        for name in d.names:
            rows.append(
                {
                    "output": col,
                    "factor": name,
                    "method": d.method,
                    "n_used": got["n_used"],
                    "n_of": got["n_of"],
                    **got.get(name, {}),
                }
            )
    base = ["output", "factor", "method", "n_used", "n_of"]
    return pd.DataFrame(rows).reindex(columns=base + list(COLUMNS[d.method]))


__all__ = ["METHODS", "Design", "indices", "sample"]
