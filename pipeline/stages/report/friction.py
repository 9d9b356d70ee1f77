"""The ground's friction in the report: where the dataset's readings differ in their friction
coefficient `mu_g` (the friction cone, docs/MODEL.md D7; configs/friction.toml), the paper's
four f50 and the forward rescue factor against mu, one panel per reading (friction.csv)."""

from __future__ import annotations

import html
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from kernels.params import PI, ReadingError, load_reading
from pipeline.stages.report.style import CONDITION_COLORS, Figure, plt, save_panels

# the paper's four conditions: (label, direction, phi_m / pi)
CONDITIONS = (
    ("forward, unmodulated", "forward", 0.05),
    ("forward, φ_m = 0", "forward", 0.0),
    ("backward, unmodulated", "backward", 0.05),
    ("backward, φ_m = 0.08π", "backward", 0.08),
)


def friction_table(th: pd.DataFrame) -> pd.DataFrame:
    """Per model of the thresholds table `th` (its f50 per model, direction and phi_m): the
    reading it is apart from its friction (the readings equal but for `mu_g` share one),
    mu, each condition's f50 and interval over onset phases (NaN where P(walk) crosses one
    half more than once), and the forward rescue factor. Empty unless two of the models
    differ only in mu."""
    if "model" not in th or th.empty:
        return pd.DataFrame()
    readings = {}
    for m in th.model.unique():
        try:
            readings[m] = load_reading(m)
        except ReadingError:  # a dataset whose reading file has gone: no friction to compare
            continue

    def body(r):  # a reading apart from its ground's friction
        return (r.variant, replace(r.params, mu_g=math.inf), r.weights, r.start)

    groups: dict = {}
    for m, r in readings.items():
        groups.setdefault(body(r), []).append(m)
    rows = []
    for members in groups.values():
        mus = {readings[m].params.mu_g for m in members}
        if len(mus) < 2:
            continue
        name = min((readings[m].name for m in members), key=len)
        for m in members:
            row: dict = {"reading": name, "model": m, "mu": readings[m].params.mu_g}
            t = th[th.model == m]
            for label, direction, pm in CONDITIONS:
                c = t[(t.direction == direction) & np.isclose(t.phi_m_rad, pm * PI)]
                ok = len(c) == 1 and int(c.n_crossings.iloc[0]) <= 1
                for k in ("f50_N", "f50_ci_low_N", "f50_ci_high_N"):
                    row[f"{label}: {k}"] = float(c[k].iloc[0]) if ok else math.nan
            row["rescue_forward"] = (
                row["forward, φ_m = 0: f50_N"] / row["forward, unmodulated: f50_N"]
            )
            rows.append(row)
    return pd.DataFrame(rows).sort_values(["reading", "mu"]) if rows else pd.DataFrame()


def write_friction(th: pd.DataFrame, out: Path, source: str) -> tuple[str, list[Figure]]:
    """friction.csv, its HTML table and the f50-against-mu figure ('' and [] when the
    dataset's readings do not differ in mu)."""
    tab = friction_table(th)
    if tab.empty:
        return "", []
    tab.to_csv(out / "friction.csv", index=False)
    names = list(dict.fromkeys(tab.reading))
    fig, axs = plt().subplots(1, len(names), figsize=(4.6 * len(names), 3.6), squeeze=False)
    for ax, name in zip(axs[0], names, strict=True):
        g = tab[tab.reading == name]
        mus = sorted(g.mu)  # one evenly spaced position per coefficient, inf last
        x = np.array([mus.index(m) for m in g.mu], dtype=float)
        for label, _, _ in CONDITIONS:
            y = g[f"{label}: f50_N"].to_numpy()
            lo = y - g[f"{label}: f50_ci_low_N"].clip(lower=0).to_numpy()
            hi = g[f"{label}: f50_ci_high_N"].clip(upper=400).to_numpy() - y
            ax.errorbar(x, y, yerr=[lo, hi], color=CONDITION_COLORS[label], marker="o",
                        capsize=3, lw=1.2, label=label)  # fmt: skip
        ax.set_xticks(range(len(mus)), ["∞" if math.isinf(m) else f"{m:g}" for m in mus])
        ax.tick_params(labelsize=10)
        ax.set_xlabel("ground friction coefficient μ", fontsize=10)
        ax.set_title(name, fontsize=10)
        ax.axhline(20, color="#999999", lw=0.8, ls=":")
        ax.axhline(150, color="#999999", lw=0.8, ls="--")
    fname = save_panels(fig, axs, "f50, push force (N)", out, "friction_f50")
    cap = (
        "f50 of the paper's four conditions (0.5 s pushes; φ_m for 2 s) against the ground's "
        "friction coefficient μ (the friction cone, docs/MODEL.md D7), one panel per reading; "
        "μ on an ordinal axis; bars: the interval over onset phases (ends at 0 N and 400 N drawn there when "
        "unbounded); a condition whose P(walk) crosses one half more than once has no f50 and "
        "no point; dotted 20 N and dashed 150 N: the paper's thresholds. friction.csv has the "
        f"numbers. {source}."
    )
    return _html(tab), [
        Figure(fname, "friction", "The paper's push on ground of finite friction", cap)
    ]


def _html(tab: pd.DataFrame) -> str:
    e = html.escape

    def cell(r, label):
        f = r[f"{label}: f50_N"]
        if not np.isfinite(f):
            return "non-monotone"
        lo, hi = r[f"{label}: f50_ci_low_N"], r[f"{label}: f50_ci_high_N"]
        lo_t = "−∞" if not np.isfinite(lo) else f"{lo:.0f}"
        hi_t = "∞" if not np.isfinite(hi) else f"{hi:.0f}"
        return f"{f:.1f} [{lo_t}, {hi_t}]"

    head = "".join(f"<th>{e(c)}</th>" for c in ["reading", "μ", *(c[0] for c in CONDITIONS)])
    rows = []
    for _, r in tab.iterrows():
        mu = "∞" if not np.isfinite(r.mu) else f"{r.mu:g}"
        cells = "".join(f"<td>{e(cell(r, c[0]))}</td>" for c in CONDITIONS)
        rows.append(f"<tr><td>{e(r.reading)}</td><td>{mu}</td>{cells}"
                    f"<td>{r.rescue_forward:.2f}</td></tr>")  # fmt: skip
    return (
        "<p>The paper's experiment on ground of finite friction: each reading beside copies "
        "of it whose ground caps the tangential force at μ F_n (the foot slides beyond). "
        "f50 (N) [interval over onset phases]; the rescue factor is f50 forward with φ_m = 0 "
        "over f50 forward unmodulated.</p>"
        f"<table><tr>{head}<th>rescue ×</th></tr>{''.join(rows)}</table>"
    )
