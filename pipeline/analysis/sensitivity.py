"""Global sensitivity analysis (SALib): which constants an output depends on.

- **Morris** (elementary effects, Morris 1991; μ* of Campolongo et al. 2007): `samples`
  trajectories of k + 1 points through a `levels`-level grid of the factors' ranges; per
  factor and output μ* (the mean absolute effect: how much it matters), σ (their spread:
  interaction or non-linearity) and μ (signed), with a bootstrap interval on μ*.
- **Sobol'** (Saltelli 2002 sampling): first-order S1 and total ST indices, each with its
  bootstrap interval.

A sample point whose output is undefined (NaN: a gait output of a point that does not walk)
cannot enter either method as a number. Morris drops the trajectories that contain one and
says how many it used; Sobol' needs every point of its design, so its indices for such an
output are NaN, with the number of missing points named. Outputs that are defined at every
point (walks, P(walk): 0 where the point does not walk) keep every point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

METHODS = ("morris", "sobol")
COLUMNS = {  # each method's index columns, in sensitivity.csv's order
    "morris": ("mu_star", "mu_star_ci_low", "mu_star_ci_high", "sigma", "mu"),
    "sobol": ("S1", "S1_ci_low", "S1_ci_high", "ST", "ST_ci_low", "ST_ci_high"),
}
LEVEL = 0.95  # the bootstrap intervals' level
N_BOOT = 1000  # bootstrap resamples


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


def _morris(d: Design, x: np.ndarray, y: np.ndarray) -> dict:
    """Morris indices of one output over complete trajectories only."""
    # deferred: loads SALib
    from SALib.analyze import morris

    k = len(d.names)
    traj = y.reshape(-1, k + 1)
    keep = np.isfinite(traj).all(axis=1)
    out = {"n_used": int(keep.sum()), "n_of": len(traj)}
    if keep.sum() < 2:  # an effect needs a trajectory, its interval two
        return out
    xs = x.reshape(len(traj), k + 1, k)[keep].reshape(-1, k)
    r = morris.analyze(
        d.problem,
        xs,
        traj[keep].ravel(),
        num_resamples=N_BOOT,
        conf_level=LEVEL,
        num_levels=d.levels,
        seed=d.seed,
    )
    for i in range(k):
        out[d.names[i]] = {
            "mu": float(r["mu"][i]),
            "mu_star": float(r["mu_star"][i]),
            "mu_star_ci_low": float(r["mu_star"][i] - r["mu_star_conf"][i]),
            "mu_star_ci_high": float(r["mu_star"][i] + r["mu_star_conf"][i]),
            "sigma": float(r["sigma"][i]),
        }
    return out


def _sobol(d: Design, y: np.ndarray) -> dict:
    """Sobol' S1 and ST of one output (NaN where a point is undefined)."""
    # deferred: loads SALib
    from SALib.analyze import sobol

    out = {"n_used": int(np.isfinite(y).sum()), "n_of": len(y)}
    if not np.isfinite(y).all():
        return out
    r = sobol.analyze(
        d.problem, y, calc_second_order=False, num_resamples=N_BOOT, conf_level=LEVEL, seed=d.seed
    )
    for i, name in enumerate(d.names):
        out[name] = {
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
        got = _morris(d, x, y) if d.method == "morris" else _sobol(d, y)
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
