"""The phase response curve of walking (Funato et al. 2016; Yamasaki, Nomura & Sato 2003):
a recovered walker's `phase_shift` against the onset phase of its push, per force."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pandas as pd

from pipeline.analysis.perturbations import KINDS, kind_of
from pipeline.analysis.thresholds import condition_columns
from pipeline.axes import PHASE
from pipeline.stages.report.style import Figure, plt, save_panels

PUSH = next(k for k in KINDS if k.name == "push")
FORCE = PUSH.column  # N

MIN_PHASES = 8  # fewer onset phases draw no curve
# N: pushes this weak are a control, not a stimulus: the spread of their shifts is the floor
# the gait's own sensitivity leaves (a 0.01 N push shifts it by up to 0.02 cycles after 20 s)
FLOOR_N = 0.1


def floor(df: pd.DataFrame) -> float:
    """The PRC's resolution: the rms phase shift (cycles) of recovered walkers pushed by
    0 < |F| <= `FLOOR_N` (NaN where the dataset has none)."""
    f = df[FORCE].abs()
    x = df.phase_shift[(f > 0) & (f <= FLOOR_N) & df.recovered].to_numpy(dtype=float)
    return float((x**2).mean() ** 0.5) if len(x) else float("nan")


def prc_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per condition (every axis that varies but the force and the phase), force and onset
    phase: the mean phase shift of the recovered walkers (cycles) and how many recovered;
    the push walkers and the unpushed."""
    mine = df[kind_of(df).isin([PUSH.name, "none"])]
    by = [c for c in condition_columns(mine) if mine[c].nunique() > 1]
    g = mine.groupby([*by, FORCE, PHASE], observed=True)
    return g.agg(
        phase_shift=("phase_shift", "mean"),
        n_recovered=("recovered", "sum"),
        n_walkers=("recovered", "size"),
    ).reset_index()


def fig_prc(df: pd.DataFrame, out: Path, source: str) -> tuple[pd.DataFrame, list[Figure]]:
    """prc.csv and prc.png where the dataset has recovered pushed walkers at
    `MIN_PHASES` or more onset phases; nothing otherwise."""
    if "phase_shift" not in df or df[PHASE].nunique() < MIN_PHASES:
        return pd.DataFrame(), []
    t = prc_table(df)
    pushed = t[(t[FORCE] != 0) & (t.n_recovered > 0)]
    if pushed.empty:
        return t, []
    t.to_csv(out / "prc.csv", index=False)
    facets = [
        c for c in t.columns if c not in (FORCE, PHASE, "phase_shift", "n_recovered", "n_walkers")
    ]
    groups = list(t.groupby(facets, sort=True)) if facets else [((), t)]
    forces = sorted(f for f in t[FORCE].unique() if abs(f) > FLOOR_N)
    res = floor(df)
    tall = max(4.4, 1.2 + 0.2 * len(forces))  # in: the legend, one line a force, at 10 pt
    fig, axs = plt().subplots(
        1, len(groups), figsize=(5.0 * len(groups), tall), squeeze=False, sharey=True
    )
    fmax = max(abs(f) for f in forces)
    for ax, (key, g) in zip(axs[0], groups, strict=True):
        key = key if isinstance(key, tuple) else (key,)
        for f in forces:
            h = g[g[FORCE] == f].sort_values(PHASE)
            col = plt().get_cmap("RdBu_r")(0.5 + 0.5 * f / fmax)
            ax.plot(h[PHASE], h.phase_shift, "o-", ms=2.5, lw=1, color=col, label=f"{f:+g} N")
        ax.axhline(0, color="k", lw=0.6)
        if res == res:  # the control's spread
            ax.axhspan(-res, res, color="0.85", zorder=0, label=f"floor ±{res:.3f}")
        ax.set_xlabel("onset phase (cycle from leg A touchdown)", fontsize=10)
        title = ", ".join(
            f"{c} {v:g}" if isinstance(v, float) else str(v)
            for c, v in zip(facets, key, strict=True)
        )
        ax.set_title(textwrap.fill(title, 42) or "all walkers", fontsize=10)
    name = save_panels(fig, axs, "phase shift (cycles, + advance)", out, "prc")
    floor_text = (
        f"The grey band is the resolution the gait allows: ±{res:.3f} cycles, the rms shift "
        f"of the control pushes of at most {FLOOR_N:g} N, which no response of the rhythm "
        "explains (a line inside it is not resolved)."
        if res == res
        else f"No control pushes (|F| <= {FLOOR_N:g} N): the resolution is not measured here."
    )
    cap = (
        "Phase response curve: the phase shift of leg A's touchdowns after recovery against "
        "the walker's own condition's (cycles; positive: advanced), read at the end of the "
        "run, against the push's onset phase, one line per force (red forward, blue "
        f"backward), mean over the recovered walkers. {floor_text} The time step alone "
        f"would resolve about 0.0008 cycles at dt = 5e-4 s. prc.csv has the values. {source}."
    )
    return t, [Figure(name, "phase", "Phase response curve", cap)]
