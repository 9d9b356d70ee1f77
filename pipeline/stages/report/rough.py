"""Rough ground in the report: the mean first-passage time in steps per condition
(`analysis.metastability`; mfpt.csv) and the Kaplan–Meier survival over steps per σ."""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.analysis.metastability import ended, km_curve, mfpt_table
from pipeline.analysis.perturbations import KINDS, condition_of, kind_of
from pipeline.stages.report.kinds import policy_label
from pipeline.stages.report.style import Figure, plt, save_panels

ROUGH = next(k for k in KINDS if k.name == "rough_terrain")
SIGMA = ROUGH.column  # the ground's roughness, m


def rough_conditions(df: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """The rough-ground walkers and the level ones beside them (σ = 0), and the columns a
    condition is taken per: σ and every other axis that varies among them (never the
    terrain seed or the onset phase, the sampling units)."""
    mine = df[kind_of(df).isin([ROUGH.name, "none"])]
    by = [c for c in condition_of(mine, ROUGH) if mine[c].nunique() > 1]
    return mine, [*by, SIGMA]


def write_mfpt(df: pd.DataFrame, out: Path, source: str) -> tuple[pd.DataFrame, list[Figure]]:
    """mfpt.csv and the survival-over-steps figure, for a dataset with rough ground."""
    mine, by = rough_conditions(df)
    table = mfpt_table(mine, by)
    table.to_csv(out / "mfpt.csv", index=False)
    others = by[:-1]
    groups = list(mine.groupby(others, sort=True)) if others else [((), mine)]
    fig, axs = plt().subplots(
        1, len(groups), figsize=(5.2 * len(groups), 3.6), squeeze=False, sharey=True
    )
    for ax, (key, g) in zip(axs[0], groups, strict=True):
        key = key if isinstance(key, tuple) else (key,)
        cond = dict(zip(others, key, strict=True))
        sigmas = sorted(g[SIGMA].unique())
        cmap = plt().get_cmap("viridis")
        for i, sg in enumerate(sigmas):
            h = g[g[SIGMA] == sg]
            km = km_curve(h.steps_to_fall.to_numpy(), ended(h.outcome))
            col = cmap(i / max(1, len(sigmas) - 1))
            ax.step(km.steps, km.survival, where="post", color=col, label=f"σ = {100 * sg:g} cm")
        ax.set_xlabel("steps on the rough ground", fontsize=10)
        ax.set_title(_title(cond), fontsize=10)
        ax.set_ylim(-0.02, 1.02)
    name = save_panels(fig, axs, "fraction still walking", out, "mfpt_survival")
    cap = (
        "Kaplan–Meier survival over steps on rough ground (statsmodels SurvfuncRight; a "
        "walker still walking at the horizon is censored there), one line per ground "
        "roughness σ, pooled over terrain seeds and onset phases; one panel per other "
        f"condition. mfpt.csv gives the mean first-passage time per line. {source}."
    )
    return table, [Figure(name, "rough", "Steps to fall on rough ground", cap)]


def _title(cond: dict) -> str:
    """A panel's condition: the model reading, then the controller if any other axis varies."""
    rest = {c: v for c, v in cond.items() if c != "model"}
    parts = [str(cond["model"])] if "model" in cond else []
    if rest or not parts:
        parts.append(policy_label(rest))
    return ", ".join(parts)


def mfpt_html(table: pd.DataFrame) -> str:
    """The MFPT table as HTML: one row per condition."""
    e = html.escape
    cols = [c for c in table.columns if not c.startswith(("mfpt", "km_", "n_", "censored"))]
    head = "".join(f"<th>{e(c)}</th>" for c in cols)
    rows = []
    for r in table.itertuples(index=False):
        d = r._asdict()
        cells = "".join(
            f"<td>{e(f'{d[c]:g}' if isinstance(d[c], float) else str(d[c]))}</td>" for c in cols
        )
        m = d["mfpt_steps"]
        lo, hi = d["mfpt_ci_low_steps"], d["mfpt_ci_high_steps"]
        how = "" if d["mfpt_ci_method"] == "seed bootstrap" else " exact"
        txt = (
            f"∞ (no fall; ≥ {lo:.0f}, one-sided)"
            if not np.isfinite(m)
            else f"{m:.1f} [{lo:.1f}, {'∞' if not np.isfinite(hi) else f'{hi:.1f}'}]{how}"
        )
        rows.append(
            f"<tr>{cells}<td>{e(txt)}</td><td>{d['n_walkers']}</td><td>{d['n_seeds']}</td>"
            f"<td>{d['censored_fraction']:.2f}</td></tr>"
        )
    return (
        "<p>Mean first-passage time (MFPT, steps to fall; Byl &amp; Tedrake 2009) under the "
        "geometric model (falls over steps walked), its 95 % interval from a bootstrap over "
        "terrain seeds (the sampling unit), or, below 10 falls, where a bootstrap has too few "
        "to resample, the model's exact (Garwood) interval, marked 'exact', one-sided with no "
        "fall; mfpt.csv has both intervals and the Kaplan–Meier median.</p>"
        f"<table><tr>{head}<th>MFPT (steps) [95 %]</th><th>walkers</th><th>seeds</th>"
        f"<th>censored</th></tr>{''.join(rows)}</table>"
    )
