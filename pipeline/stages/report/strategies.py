"""Strategies head to head (configs/strategies.toml): one row per strategy, perturbation
kind and direction, with s50 and its interval (σ50 and the MFPT on rough ground) and the
strategy's cost on the unperturbed gait; and the strategies x perturbations figure.

A strategy is a walker's controller condition: its model reading (where several), its
φ_c policy and φ_m (`kinds.policy_label`), and its CPG reset (`Axis.strategy` "reset").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from kernels.params import DEFAULT_READING, PI
from pipeline import axes
from pipeline.analysis.metastability import ended, mfpt_row
from pipeline.analysis.perturbations import KINDS, kind_of, size_estimates
from pipeline.axes import AXES, PHASE, phi_normal_default, sampling_units
from pipeline.stages.report.kinds import policy_label
from pipeline.stages.report.style import Figure, plt, save

RESET = next(a.column for a in AXES if a.strategy == "reset")
PHI_M = next(a.column for a in AXES if a.strategy == "knee" and a.kind == "angle")
MODEL = next(a.column for a in AXES if a.kind == "model")
ROUGH = next(k for k in KINDS if k.name == "rough_terrain")
(SEED,) = [c for c in sampling_units() if c != PHASE]  # the terrain seed
MFPT_SIGMA_M = 0.004  # the rough-ground row's MFPT is at this sigma (m)


def strategy_label(cond: dict, several_models: bool) -> str:
    """A controller condition in words: [model, ] policy [+ CPG reset r]. The knee
    strategy is named by its φ_m alone: its window is the kind's protocol (the paper's 2 s
    after a push, held under a lasting perturbation)."""
    parts = [str(cond[MODEL])] if several_models and MODEL in cond else []
    phim = float(cond.get(PHI_M, phi_normal_default()))
    knee = not np.isclose(phim, phi_normal_default())
    if axes.policy_label(cond) is not None:  # a policy with its own words
        base = policy_label(cond)
    elif knee:
        base = f"knee φ_m = {phim / PI:.3g}π"
    else:
        base = "no modulation"
    r = float(cond.get(RESET, 0.0))
    if r > 0:
        base = f"{base} + CPG reset {r:g}" if base != "no modulation" else f"CPG reset {r:g}"
    return ", ".join([*parts, base])


def _strategy_columns(df: pd.DataFrame) -> list[str]:
    """The columns of a walker's controller: the strategy axes (`Axis.strategy`), the
    speed policy's inputs (`Axis.controller`) and the model, where they vary."""
    cols = [a.column for a in AXES if a.strategy or a.controller] + [MODEL]
    return [c for c in cols if c in df and df[c].nunique() > 1]


def strategies_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per strategy x kind x direction: s50 [95 %] in the kind's unit, the MFPT at
    `MFPT_SIGMA_M` on rough ground, and the cost: the unperturbed walkers' mean speed under
    the strategy minus that of the unmodulated default (m/s)."""
    cols = _strategy_columns(df)
    several = MODEL in cols
    est = size_estimates(df)
    if est.empty:
        return est
    keys = [c for c in cols if c in est]
    base_speed = {}
    unpert = df[kind_of(df) == "none"]
    for key, g in unpert.groupby(keys, sort=True) if keys else [((), unpert)]:
        key = key if isinstance(key, tuple) else (key,)
        base_speed[key] = float(g.mean_speed_mps.mean())
    labels = {k: strategy_label(dict(zip(keys, k, strict=True)), several) for k in base_speed}
    default = strategy_label({MODEL: DEFAULT_READING}, several)  # the unmodulated default
    ref = [k for k, lab in labels.items() if lab == default]
    v0 = base_speed[ref[0]] if ref else float("nan")
    sizes = {
        k.name: float(k.size(df[k.column].to_numpy(float)).max()) for k in KINDS if k.column in df
    }
    rows = []
    for r in est.itertuples(index=False):
        d = r._asdict()
        key = tuple(d[c] for c in keys)
        row = {
            "strategy": labels.get(key, strategy_label(dict(zip(keys, key, strict=True)), several)),
            "perturbation": d["perturbation"],
            "direction": d["direction"],
            "size_unit": d["size_unit"],
            "s50": d["s50"],
            "s50_ci_low": d["s50_ci_low"],
            "s50_ci_high": d["s50_ci_high"],
            "s50_ci_level": d["s50_ci_level"],
            "fit": d["fit"],
            "n_crossings": d["n_crossings"],
            "mfpt_steps": np.nan,
            "mfpt_ci_low_steps": np.nan,
            "mfpt_ci_high_steps": np.nan,
            "cost_speed_mps": base_speed.get(key, np.nan) - v0,
            "baseline": labels.get(key) == default,
            **{c: d[c] for c in keys},
        }
        top = sizes.get(d["perturbation"], np.inf)
        if np.isfinite(row["s50"]) and not 0.0 <= row["s50"] <= top:  # extrapolated
            row.update(s50=np.nan, fit=f"{d['fit']}, s50 outside 0..{top:g}")
        if d["perturbation"] == ROUGH.name:
            g = df[np.isclose(df[ROUGH.column], MFPT_SIGMA_M)]
            for c in keys:
                g = g[g[c] == d[c]]
            if len(g):
                seeds = g[SEED].to_numpy()
                m = mfpt_row(g.steps_to_fall.to_numpy(), ended(g.outcome), seeds)
                row.update(
                    {k: m[k] for k in ("mfpt_steps", "mfpt_ci_low_steps", "mfpt_ci_high_steps")}
                )
        rows.append(row)
    t = pd.DataFrame(rows)
    return pd.concat([t, _best_knee(t)], ignore_index=True)


def _best_knee(t: pd.DataFrame) -> pd.DataFrame:
    """'knee, best φ_m' rows (and with the reset): per kind and direction, the knee variant
    with the largest s50 (an all-walk fit ranks by its lower bound), as the paper's window
    with each kind's best φ_m."""
    out = []
    knee = t[t.strategy.str.contains("knee φ_m")]
    fam = knee.strategy.str.replace(r"knee φ_m = [^ ,+]+", "knee, best φ_m", regex=True)
    for (f, _, _), g in knee.groupby([fam, knee.perturbation, knee.direction]):
        rank = np.where(
            np.isfinite(g.s50), g.s50, np.where(g.fit == "all_walk", g.s50_ci_low, -np.inf)
        )
        best = g.iloc[int(np.argmax(rank))].copy()
        best["best_of"] = best.strategy
        best["strategy"] = f
        best["baseline"] = False
        out.append(best)
    return pd.DataFrame(out)


def fig_strategies(t: pd.DataFrame, out: Path, source: str) -> list[Figure]:
    """A strategies x perturbations heat map: each cell the strategy's s50 over the
    unmodulated default's for that kind and direction (log2 colour), with the value."""
    if t.empty:
        return []
    t = t.assign(cell=t.perturbation + " " + t.direction)
    base = t[t.baseline].set_index("cell").s50
    t = t.assign(ratio=t.s50 / t.cell.map(base))
    m = t.pivot_table(index="strategy", columns="cell", values="ratio", aggfunc="first")
    fig, ax = plt().subplots(figsize=(1.5 + 1.3 * m.shape[1], 1.4 + 0.42 * m.shape[0]))
    z = np.log2(m.to_numpy(dtype=float))
    im = ax.imshow(z, cmap="RdBu", vmin=-2, vmax=2, aspect="auto")
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            v = m.to_numpy()[i, j]
            ax.text(
                j,
                i,
                "–" if not np.isfinite(v) else f"{v:.2g}",
                ha="center",
                va="center",
                fontsize=10,
            )
    ax.set_xticks(
        range(m.shape[1]), [c.replace("_", " ") for c in m.columns], rotation=90, fontsize=10
    )
    ax.set_yticks(range(m.shape[0]), m.index, fontsize=10)
    fig.colorbar(im, ax=ax, label="log2(s50 / unmodulated s50)", shrink=0.8)
    fig.tight_layout()
    name = save(fig, out, "strategies")
    cap = (
        "Strategies against perturbations: each cell is the strategy's s50 (the size half "
        "the onset phases survive; σ50 on rough ground, over terrain seeds) over the "
        "unmodulated default's for that kind and direction; blue better, red worse; – where "
        "the fit has no s50 (every walker walks or every one falls). strategies.csv has the "
        f"values, intervals, MFPT at {1000 * MFPT_SIGMA_M:g} mm and costs. {source}."
    )
    return [Figure(name, "kinds", "Strategies against perturbations", cap)]
