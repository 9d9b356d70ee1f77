"""Survival against each perturbation kind: the tolerated size (s50, f50's analogue) per
condition, and the table of kind x best phi_m x gain.

Every walker meets at most one kind (the push, a sustained force, an ankle impairment);
unperturbed walkers count as size 0 of every kind. The size is in the kind's own unit and
grows with the perturbation: |F| (N) for the forces, in a direction; 1 - scale for an ankle
impairment (0: intact, 1: no ankle torque). The survival fit is the push's
(`analysis.survival.fit_survival`: logistic GLM over the onset phases, profile interval).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from pipeline.analysis.survival import fit_survival
from pipeline.axes import AXIS, PHASE, Axis, axis_columns, perturbation_axes, sampling_units


@dataclass(frozen=True)
class Kind:
    name: str  # the `perturbation` column's value
    column: str  # the dataset column of its size
    unit: str
    directional: bool  # forces have a direction; an impairment does not
    neutral: float  # the column's value of no perturbation
    directions: tuple[str, ...] = ("forward", "backward")  # names of the + and - sides

    def size(self, v: np.ndarray) -> np.ndarray:
        """The size (kind's unit, >= 0) of column values `v`."""
        return np.abs(v - self.neutral)


def _kind(a: Axis) -> Kind:
    return Kind(
        a.perturbation or a.name,
        a.column,
        a.unit,
        bool(a.directions),
        float(a.default),
        a.directions or ("forward", "backward"),
    )


# one kind per perturbation axis of the table (`Axis.perturbation`)
KINDS = tuple(_kind(a) for a in perturbation_axes())


def kind_of(df: pd.DataFrame) -> pd.Series:
    """Each walker's perturbation kind ('none' unperturbed, 'combined' for several)."""
    hit = pd.DataFrame(
        {k.name: (df[k.column] != k.neutral) if k.column in df else False for k in KINDS},
        index=df.index,
    )
    n = hit.sum(axis=1)
    out = hit.idxmax(axis=1).where(n == 1, "none")
    return out.where(n <= 1, "combined")


def present_kinds(df: pd.DataFrame) -> list[Kind]:
    kinds = set(kind_of(df))
    return [k for k in KINDS if k.name in kinds]


def condition_of(df: pd.DataFrame, k: Kind) -> list[str]:
    """The columns a condition of kind `k` is taken per: every axis column of the dataset
    (``params.*`` included) but the sampling units (the onset phase, the terrain seed),
    over which survival is a probability, and the size columns of the kinds, its own
    included. Nothing else is pooled."""
    skip = {kk.column for kk in KINDS} | set(sampling_units())
    return [c for c in axis_columns(df.columns) if c not in skip]


def size_rows(df: pd.DataFrame, k: Kind, with_phase: bool = False):
    """(condition dict, direction, sizes, walked) per condition and direction of kind `k`;
    `with_phase` adds each walker's sampling unit (`design_units`; None where the dataset
    has none). The size-0 walkers are those of the kind's own design (`own_design`)."""
    kinds = kind_of(df)
    mine = df[(kinds == k.name) | (kinds == "none")]
    by = [
        c
        for c in condition_of(mine, k)
        if mine[c].nunique(dropna=False) > 1 or c in ("phi_m_rad", "window_s")
    ]
    groups = mine.groupby(by, observed=True, sort=True) if by else [((), mine)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        cond = dict(zip(by, key, strict=True))
        g = own_design(g, k)
        v = g[k.column].to_numpy(dtype=float)
        if not (v != k.neutral).any():
            continue
        plus, minus = k.directions
        dirs = ((plus, v >= 0), (minus, v <= 0)) if k.directional else (("-", v == v),)
        units = design_units(g, k)
        for direction, sel in dirs:
            if (v[sel] != k.neutral).any():
                walked = (g.outcome.astype(str) == "walking")[sel]
                if not with_phase:
                    yield cond, direction, k.size(v[sel]), walked
                    continue
                yield cond, direction, k.size(v[sel]), walked, None if units is None else units[sel]


def _unit_columns(g: pd.DataFrame, k: Kind) -> list[str]:
    """The sampling-unit columns kind `k`'s perturbed walkers in `g` vary over."""
    pert = g[g[k.column] != k.neutral]
    return [c for c in sampling_units() if c in g and pert[c].nunique() > 1]


def own_design(g: pd.DataFrame, k: Kind) -> pd.DataFrame:
    """One condition's walkers of kind `k` with only the size-0 walkers of its own sampling
    design: those at sampling-unit values (onset phase, terrain seed) that its perturbed
    walkers use, each distinct walker once. An unperturbed walker of another design (the
    8 onset phases of a push grid beside rough ground's seeds at phase 0) would otherwise
    add units the kind never sampled."""
    pert = g[k.column] != k.neutral
    units = [c for c in sampling_units() if c in g]
    keep = pert.copy()
    zero = ~pert
    for c in units:
        zero &= g[c].isin(set(g.loc[pert, c]))
    keep |= zero
    axes_cols = [c for c in axis_columns(g.columns)]
    dup = g.duplicated(subset=axes_cols) & zero  # the same walker from two grids: once
    return g[keep & ~dup]


def design_units(g: pd.DataFrame, k: Kind) -> pd.Series | None:
    """Each walker's sampling unit for kind `k`'s interval: the terrain seed where the
    kind's walkers vary over it (rough ground: a seed's phases kept together), else the
    onset phase; None where the dataset has neither."""
    cols = _unit_columns(g, k)
    seed = [c for c in cols if c != PHASE]
    if seed:
        return g[seed[0]].reset_index(drop=True)
    return g[PHASE].reset_index(drop=True) if PHASE in g else None


def size_estimates(df: pd.DataFrame) -> pd.DataFrame:
    """One row per kind, condition and direction: s50 (the size half the onset phases
    survive) with its 95 % interval, in the kind's unit, and the fit's other fields."""
    out = []
    for k in present_kinds(df):
        for cond, direction, size, walked, ph in size_rows(df, k, with_phase=True):
            units = None if ph is None else np.asarray(ph)
            fit = fit_survival(np.asarray(size), np.asarray(walked), phases=units)
            f = asdict(fit)
            if f["interval"] == "phase" and ph is not None and ph.name != PHASE:
                f["interval"] = "seed"  # the same order-statistic interval, over seeds
            out.append(
                {
                    "perturbation": k.name,
                    "size_unit": k.unit,
                    "direction": direction,
                    **cond,
                    "s50": f["f50_N"],
                    "s50_ci_low": f["f50_ci_low_N"],
                    "s50_ci_high": f["f50_ci_high_N"],
                    "s50_ci_level": f["ci_level"],
                    "fit": f["fit"],
                    "interval": f["interval"],
                    "n_crossings": f["n_crossings"],
                    "crossings": f["crossings_N"],
                    "n_walkers": f["n_walkers"],
                    "n_sizes": f["n_forces"],
                }
            )
    return pd.DataFrame(out)


def monotone(row) -> bool:
    """Whether a size estimate's survival curve crosses one half at most once."""
    return not (row.n_crossings > 1)


def tolerated(est: pd.DataFrame) -> np.ndarray:
    """The size each s50 row tolerates, to rank the phi_m: its s50; for an all-walk fit
    (censored: s50 lies above every size tried) its interval's lower end; for a curve that
    is not monotone its first crossing of one half (it falls below one half there, whatever
    it does at larger sizes: its fitted s50 can lie far outside the sizes tried)."""

    def first(c) -> float:
        s = str(c)
        return float(s.split(";")[0]) if s not in ("", "nan", "None") else np.nan

    rank = np.where(
        np.isfinite(est.s50), est.s50, np.where(est.fit == "all_walk", est.s50_ci_low, -np.inf)
    )
    out = np.where(est.n_crossings > 1, est.crossings.map(first), rank).astype(float)
    return np.where(np.isnan(out), -np.inf, out)  # never ranked above a real size


def best_modulation(est: pd.DataFrame, phi_normal: float) -> pd.DataFrame:
    """Per kind, direction and condition (every axis column of `est` but phi_m: the window,
    the model, a gust's period, ``params.*``, ...; nothing pooled): the phi_m with the
    largest tolerated size (`tolerated`), its gain over the unmodulated one (phi_m =
    phi_normal), whether their intervals are disjoint (never, where either curve is not
    monotone), and the sign of the modulation (+1: a more flexed knee, -1: a more extended
    one)."""
    phim = AXIS["phi_m"]
    if est.empty or phim.column not in est:
        return pd.DataFrame()
    skip = set(phim.columns)
    keys = ["perturbation", "direction"] + [c for c in axis_columns(est.columns) if c not in skip]
    rows = []
    for key, g in est.groupby(keys, sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        base = g[np.isclose(g.phi_m_rad, phi_normal)]
        if base.empty:
            continue
        rank = tolerated(g)
        b_rank = float(rank[np.flatnonzero(np.isclose(g.phi_m_rad, phi_normal))[0]])
        best = g.iloc[int(np.argmax(rank))]
        gain = float(np.max(rank)) - b_rank
        if not gain > 0:  # no phi_m beats the unmodulated walker
            best, gain = base.iloc[0], 0.0
        b = base.iloc[0]
        rows.append(
            {
                **dict(zip(keys, key, strict=True)),
                "size_unit": b.size_unit,
                "s50_unmodulated": b_rank,
                "best_phi_m_rad": best.phi_m_rad,
                "s50_best": b_rank + gain,
                "best_censored": best.fit == "all_walk",
                "gain": gain,
                "disjoint": bool(
                    monotone(best) and monotone(b) and best.s50_ci_low > b.s50_ci_high
                ),
                "modulation_sign": int(np.sign(round((best.phi_m_rad - phi_normal) / np.pi, 6))),
            }
        )
    return pd.DataFrame(rows)
