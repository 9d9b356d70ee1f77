"""The push experiment's figures: survival panels, f50 against phi_m, P(walk) maps, the
onset phase, the push duration and the fall time. Each returns `style.Figure`s whose
captions say what is plotted over what, what a band or bar is, and where it came from."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from kernels.params import PI
from pipeline.analysis.thresholds import PAPER
from pipeline.axes import DEFAULTS, phi_normal_default
from pipeline.stages.classify import OUTCOMES
from pipeline.stages.report.style import (
    COLORS,
    CONDITION_COLORS,
    DIRECTION_COLORS,
    Figure,
    outcome_legend,
    pi_text,
    plt,
    save,
)


@dataclass(frozen=True)
class Facet:
    """Where the figures of one facet go and what their captions name."""

    out: Path
    tag: str  # file-name suffix of the facet ("" for a sweep without facets)
    title: str  # ", model = X" and so on
    source: str  # "configs/default.toml, model walking"


def paper_conditions(th: pd.DataFrame) -> list:
    """The seed's claims (`PAPER`) whose condition this threshold table has."""
    return [
        c
        for c in PAPER
        if ((th.direction == c.direction) & np.isclose(th.phi_m_rad, c.phi_m_over_pi * PI)).any()
    ]


def default_duration(t: pd.DataFrame) -> float | None:
    d0 = DEFAULTS["push_duration_s"]
    if t.empty:
        return None
    return d0 if (t.push_duration_s == d0).any() else float(np.sort(t.push_duration_s.unique())[0])


def coverage_text(r, column: str = "ci_level") -> str:
    """' at 87.5 %': an interval's actual coverage, where the row has it."""
    level = getattr(r, column, None)
    return f" at {100 * float(level):.3g} %" if level is not None and level == level else ""


def f50_text(r) -> str:
    """f50 [low, high] N, or what the fit found instead; never a negative force."""
    if r.fit == "all_walk":
        return f"> {r.f50_ci_low_N:g} N (all survived)"
    if r.fit == "all_fall":
        return "falls even unpushed (all fell)"
    if not np.isfinite(r.f50_N):
        return "n/a"
    if r.f50_N <= 0:
        return "≤ 0 N (falls unpushed at half the phases)"
    hi = f"{r.f50_ci_high_N:.1f}" if np.isfinite(r.f50_ci_high_N) else "∞"
    lo = f"{max(r.f50_ci_low_N, 0.0):.1f}" if np.isfinite(r.f50_ci_low_N) else "−∞"  # unbounded
    sharp = ", sharp" if r.fit == "separated" else ""
    text = f"{r.f50_N:.1f} N [{lo}, {hi}{sharp}]{coverage_text(r)}"
    n_cross = int(getattr(r, "n_crossings", 0) or 0)
    if n_cross > 1:
        at = ", ".join(f"{float(c):.0f}" for c in str(r.crossings_N).split(";"))
        text += f"; non-monotone: P(walk) crosses 0.5 at {at} N"
    return text


def fig_survival(cv: pd.DataFrame, th: pd.DataFrame, fc: Facet) -> list[Figure]:
    """Small multiples: one panel per paper condition at the default push duration, with
    shared axes; points with Wilson 95 % bars, the logistic fit, f50 with its interval."""
    dur = default_duration(th)
    if dur is None:
        return []
    t, c = th[th.push_duration_s == dur], cv[cv.push_duration_s == dur]
    conds = paper_conditions(t)
    if not conds or c.force_N.nunique() < 3:
        return []
    n = len(conds)
    cols = 2 if n > 1 else 1
    rows = -(-n // cols)
    fig, axes = plt().subplots(
        rows, cols, figsize=(4.6 * cols, 3.0 * rows + 0.4), sharex=True, sharey=True, squeeze=False
    )
    n_ph = int(c.n.max()) if "n" in c and len(c) else 0
    for ax, claim in zip(axes.flat, conds, strict=False):
        col = CONDITION_COLORS[claim.label]
        phim = claim.phi_m_over_pi * PI
        k = c[(c.direction == claim.direction) & np.isclose(c.phi_m_rad, phim)]
        k = k.sort_values("force_N")
        fit = t[(t.direction == claim.direction) & np.isclose(t.phi_m_rad, phim)].iloc[0]
        ax.fill_between(k.force_N, k.p_low, k.p_high, color=col, alpha=0.25, lw=0, step="mid")
        ax.plot(k.force_N, k.p_walk, "o", ms=3, color=col)
        if fit.fit == "logit":
            f = np.linspace(k.force_N.min(), k.force_N.max(), 400)
            ax.plot(f, 1 / (1 + np.exp(-fit.slope_per_N * (f - fit.f50_N))), "-", color=col, lw=1)
        ax.axvline(claim.force_N, color="0.4", lw=0.9, ls="--")  # the force the seed names
        if np.isfinite(fit.f50_N) and fit.f50_N > 0:
            x0, x1 = float(k.force_N.min()), float(k.force_N.max())
            lo = max(fit.f50_ci_low_N, 0.0) if np.isfinite(fit.f50_ci_low_N) else x0
            hi = fit.f50_ci_high_N if np.isfinite(fit.f50_ci_high_N) else x1
            ax.errorbar([fit.f50_N], [0.5], xerr=[[max(fit.f50_N - lo, 0.0)],
                        [max(hi - fit.f50_N, 0.0)]], fmt="D", ms=5, color="k", capsize=3,
                        lw=1.2)  # fmt: skip
            for end, open_ in ((x0, not np.isfinite(fit.f50_ci_low_N)),
                               (x1, not np.isfinite(fit.f50_ci_high_N))):  # fmt: skip
                if open_:  # an unbounded end: an arrow to the edge of the forces tried
                    ax.annotate("", (end, 0.5), (fit.f50_N, 0.5),
                                arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.2})  # fmt: skip
        ax.axhline(0.5, color="0.7", lw=0.6, ls=":")
        ax.set_title(
            f"{claim.label}\n" + textwrap.fill(f"f50 = {f50_text(fit)}", 44), fontsize=10.5
        )
        ax.set_ylim(-0.05, 1.05)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("push force |F| (N)", fontsize=10)
    for ax in axes[:, 0]:
        ax.set_ylabel("P(walk)", fontsize=10)
    fig.tight_layout()
    name = save(fig, fc.out, f"survival{fc.tag}", svg=True)
    cap = (
        f"P(walk | |F|) for the paper's conditions, {dur:g} s pushes: one panel per condition, "
        f"shared axes. A point is the fraction of the {n_ph} onset phases still walking at the "
        "end of the run, the band the 95 % Wilson interval; the line is the logistic fit over "
        "all phases; the black diamond is f50 (P = 0.5) with its interval over onset "
        "phases (each phase one sample: the distribution-free interval of the median "
        "per-phase threshold, whose exact coverage, 95 % or more from 6 phases on, "
        "thresholds.csv gives as ci_level), an arrow where an end is unbounded (written −∞ or ∞); the "
        "dashed line is the force the seed names for the condition (20 N forward "
        "unmodulated, 150 N otherwise). "
        f"{fc.source}."
    )
    return [Figure(name, "paper", f"Survival curves{fc.title}", cap, svg=True)]


def fig_f50(th: pd.DataFrame, fc: Facet) -> list[Figure]:
    """f50 against phi_m per direction: the 95 % interval as bars, f90-f10 as a band, and
    the seed's claims as stars (named in the legend, not beside the star)."""
    dur = default_duration(th)
    if dur is None or th.phi_m_rad.nunique() < 2:
        return []
    t = th[th.push_duration_s == dur]
    fig, ax = plt().subplots(figsize=(8.4, 4.2))
    for direction, col in DIRECTION_COLORS.items():
        g = t[t.direction == direction].sort_values("phi_m_rad")
        if g.empty:
            continue
        x = g.phi_m_rad.to_numpy() / PI
        f50 = np.clip(g.f50_N.to_numpy(), 0, None)
        lo = np.clip(g.f50_ci_low_N.to_numpy(), 0, None)
        hi = g.f50_ci_high_N.to_numpy()
        hi = np.where(np.isfinite(hi), hi, np.nan)
        ax.fill_between(x, np.clip(g.f90_N, 0, None), g.f10_N, color=col, alpha=0.12, lw=0)
        yerr = [np.maximum(np.nan_to_num(f50 - lo), 0), np.maximum(np.nan_to_num(hi - f50), 0)]
        ax.errorbar(x, f50, yerr=yerr, fmt="-o", ms=3, color=col, capsize=2, label=direction)
        cens = (g.fit == "all_walk").to_numpy()
        if cens.any():
            ax.plot(x[cens], g.f50_ci_low_N[cens], "^", color=col, ms=6, ls="none")
    for claim in PAPER:  # a threshold the seed states: ★; a push it tested: ▽ fell, △ survived
        marker = "*" if claim.threshold else "v" if claim.check == "falls" else "^"
        what = (
            "threshold"
            if claim.threshold
            else "fell, f50 below"
            if claim.check == "falls"
            else "survived, f50 above"
        )
        ax.plot(
            [claim.phi_m_over_pi],
            [claim.force_N],
            marker=marker,
            ms=12 if claim.threshold else 9,
            ls="none",
            color=CONDITION_COLORS[claim.label],
            markeredgecolor="k",
            label=f"seed, {claim.label}: {claim.force_N:g} N ({what})",
        )
    ax.set_xlabel("φ$_m$ / π")
    ax.set_ylabel("f50 (N)")
    ax.legend(fontsize=10, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    name = save(fig, fc.out, f"f50{fc.tag}", svg=True)
    cap = (
        f"f50, the push force that half the onset phases survive, against φ_m, {dur:g} s "
        "pushes, per direction (forward vermillion, backward blue). Bars: the interval "
        "over onset phases (its coverage: thresholds.csv's ci_level); band: f90 to f10 (the forces 90 % and 10 % survive); small ▲ on a line: "
        "every force survived, f50 above the mark. Large markers: the seed's claims (Sec. 3 "
        "and Fig. 3; the paper table quotes them): ★ a threshold it states, ▽ a push it "
        f"reports toppling the walker, △ one it reports overcome. {fc.source}."
    )
    unpushed = t[(t.f50_N <= 0) | (t.fit == "all_fall")]
    if not unpushed.empty:
        at = ", ".join(pi_text(v) for v in sorted(set(unpushed.phi_m_rad)))
        cap += f" At φ_m = {at} the walker falls even unpushed (f50 drawn at 0 N)."
    return [Figure(name, "phim", f"f50 against φ_m{fc.title}", cap, svg=True)]


def pwalk_map(ax, g: pd.DataFrame, xcol: str, ycol: str, yfmt=None):
    """Fraction walking over (xcol, ycol), over every other axis (the onset phases)."""
    xs, ys = np.sort(g[xcol].unique()), np.sort(g[ycol].unique())
    frac = g.assign(w=g.outcome == "walking").groupby([ycol, xcol], observed=True).w.mean()
    grid = np.full((len(ys), len(xs)), np.nan)
    for (yv, xv), v in frac.items():
        grid[np.searchsorted(ys, yv), np.searchsorted(xs, xv)] = v
    im = ax.imshow(
        grid, origin="lower", aspect="auto", cmap="viridis", vmin=0, vmax=1, interpolation="nearest"
    )
    ticks(ax.set_xticks, ax.set_xticklabels, xs, None)
    ticks(ax.set_yticks, ax.set_yticklabels, ys, yfmt)
    return im


def ticks(set_ticks, set_labels, vals, fmt, max_ticks=9, fontsize=10):
    step = max(1, int(np.ceil(len(vals) / max_ticks)))
    idx = np.arange(0, len(vals), step)
    set_ticks(idx)
    set_labels([fmt(vals[i]) if fmt else f"{vals[i]:g}" for i in idx], fontsize=fontsize)


def fig_pwalk_maps(df: pd.DataFrame, fc: Facet) -> list[Figure]:
    """P(walk) over force x phi_m, over the onset phases; one figure per push duration."""
    if df.force_N.nunique() < 2 or df.phi_m_rad.nunique() < 2:
        return []
    figs = []
    n_ph = df.onset_phase.nunique()
    for dur in np.sort(df.push_duration_s.unique()):
        g = df[df.push_duration_s == dur]
        fig, ax = plt().subplots(figsize=(8, 4.0))
        im = pwalk_map(ax, g, "force_N", "phi_m_over_pi", yfmt=lambda v: f"{v:.2f}")
        ax.set_xlabel("push force (N), forward positive")
        ax.set_ylabel("φ$_m$ / π")
        fig.colorbar(im, ax=ax, label="P(walk)")
        fig.tight_layout()
        name = save(fig, fc.out, f"pwalk_force_phim_dur{dur:g}{fc.tag}", svg=True)
        cap = (
            f"P(walk) over push force × φ_m, {dur:g} s pushes: each cell is the fraction of "
            f"its {n_ph} onset phases still walking at the end of the run (0 dark, 1 yellow). "
            f"{fc.source}."
        )
        figs.append(Figure(name, "phim", f"P(walk), {dur:g} s push{fc.title}", cap, svg=True))
    return figs


def heat(ax, g: pd.DataFrame, xcol: str, ycol: str):
    """Categorical outcome map; a cell of mixed outcomes shows the most common one."""
    # deferred: loads PIL, matplotlib
    from matplotlib.colors import ListedColormap

    xs, ys = np.sort(g[xcol].unique()), np.sort(g[ycol].unique())
    code = {o: k for k, o in enumerate(OUTCOMES)}
    grid = np.full((len(ys), len(xs)), np.nan)
    mode = g.groupby([ycol, xcol], observed=True).outcome.agg(lambda s: s.astype(str).mode()[0])
    for (yv, xv), o in mode.items():
        grid[np.searchsorted(ys, yv), np.searchsorted(xs, xv)] = code[o]
    ax.imshow(
        grid,
        origin="lower",
        aspect="auto",
        cmap=ListedColormap([COLORS[o] for o in OUTCOMES]),
        vmin=-0.5,
        vmax=len(OUTCOMES) - 0.5,
        interpolation="nearest",
    )
    ticks(ax.set_xticks, ax.set_xticklabels, xs, None)
    ticks(ax.set_yticks, ax.set_yticklabels, ys, None)


def fig_phase(df: pd.DataFrame, best_phim: float | None, fc: Facet) -> list[Figure]:
    """Outcome over force x onset phase, unmodulated and at the best phi_m."""
    if df.onset_phase.nunique() < 2 or df.force_N.nunique() < 2:
        return []
    normal = phi_normal_default()
    conds = [("normal φ_c", normal)] + ([("best φ_m", best_phim)] if best_phim is not None else [])
    conds = [(lab, v) for lab, v in conds if np.isclose(df.phi_m_rad, v).any()]
    if not conds:
        return []
    fig, axes = plt().subplots(1, len(conds), figsize=(5 * len(conds), 3.7), squeeze=False)
    for ax, (lab, v) in zip(axes[0], conds, strict=True):
        heat(ax, df[np.isclose(df.phi_m_rad, v)], "force_N", "onset_phase")
        ax.set_title(f"{lab} = {pi_text(v)}", fontsize=10)
        ax.set_xlabel("push force (N)")
        ax.set_ylabel("onset phase (cycle)")
    outcome_legend(fig)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    name = save(fig, fc.out, f"force_phase{fc.tag}")
    durs = sorted(df.push_duration_s.unique())
    cap = (
        "Outcome of each push over force × onset phase (the phase of leg A's gait cycle at "
        "which the push begins), unmodulated and at the φ_m with the highest forward f50. "
        "A cell holding several walkers (push durations "
        f"{', '.join(f'{d:g}' for d in durs)} s) shows their most common outcome. "
        f"{fc.source}."
    )
    return [Figure(name, "phase", f"Where in the gait cycle a push is dangerous{fc.title}", cap)]


def fig_duration(df: pd.DataFrame, fc: Facet) -> list[Figure]:
    """P(walk) over force x push duration at the normal phi_c (the impulse view)."""
    if df.push_duration_s.nunique() < 2 or df.force_N.nunique() < 2:
        return []
    normal = phi_normal_default()
    g = df[np.isclose(df.phi_m_rad, normal)] if np.isclose(df.phi_m_rad, normal).any() else df
    fig, ax = plt().subplots(figsize=(7, 3.6))
    im = pwalk_map(ax, g, "force_N", "push_duration_s")
    ax.set_xlabel("push force (N)")
    ax.set_ylabel("push duration (s)")
    fig.colorbar(im, ax=ax, label="P(walk)")
    fig.tight_layout()
    name = save(fig, fc.out, f"force_duration{fc.tag}")
    cap = (
        "P(walk) over push force × push duration, unmodulated: each cell is the fraction of "
        f"its {g.onset_phase.nunique()} onset phases still walking. {fc.source}."
    )
    return [Figure(name, "phase", f"Force × push duration{fc.title}", cap)]


def fig_fall_time(df: pd.DataFrame, fc: Facet) -> list[Figure]:
    fell = df[df.t_fall_s.notna()]
    if fell.empty:
        return []

    fig, ax = plt().subplots(figsize=(6, 3.4))
    t_after = fell.t_fall_s - fell.onset_s
    for o in ("fell_forward", "fell_backward"):
        x = t_after[fell.outcome == o]
        if len(x):
            ax.hist(x, bins=40, alpha=0.75, color=COLORS[o], label=o.replace("_", " "))
    ax.set_xlabel("time of fall after push onset (s)")
    ax.set_ylabel("walkers")
    ax.legend(fontsize=10, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    name = save(fig, fc.out, f"fall_time{fc.tag}")
    cap = (
        f"When the {len(fell)} fallen walkers fell, counted from their push's onset, over "
        f"every force, φ_m and phase. {fc.source}."
    )
    return [Figure(name, "phase", f"Fall time after the push{fc.title}", cap)]
