"""The figures and the table of the perturbation kinds beside the push and of the
controller policies (`analysis.perturbations`): s50 against phi_m, P(walk) maps and
survival curves per policy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from kernels.layout import is_held
from kernels.params import PI
from pipeline import axes
from pipeline.analysis.perturbations import KINDS, kind_of, present_kinds, size_rows
from pipeline.analysis.survival import wilson
from pipeline.axes import AXIS, DEFAULTS, axis_columns, label, phi_normal_default
from pipeline.stages.report.push import pwalk_map
from pipeline.stages.report.style import DIRECTION_COLORS, Figure, pi_text, plt, policy_color, save

# the phi_m window's axis (its column is its name)
WINDOW = str(AXIS["phi_m"].lasts)


def policy_label(cond: dict) -> str:
    """'no modulation', 'window, phi_m = X pi (w)', or the condition's own policy in its
    words (`axes.policy_label`: 'speed policy, gain g ...')."""
    own = axes.policy_label(cond)
    if own is not None:
        return own
    phim = cond.get("phi_m_rad", phi_normal_default())
    if np.isclose(phim, phi_normal_default()):
        return "no modulation"
    w = cond.get(WINDOW, DEFAULTS[WINDOW])
    return f"window, φ_m = {pi_text(phim)} ({'held' if is_held(w) else f'{w:g} s'})"


def fig_policy_curves(
    df: pd.DataFrame, out: Path, source: str
) -> tuple[pd.DataFrame, list[Figure]]:
    """Per perturbation kind and direction, the survival curve (fraction of onset phases that
    walk, with its 95 % Wilson interval, against the size) of every controller condition:
    no modulation, the window policy at each phi_m, the speed policy at each gain. Returns
    the curves as a table (policy_curves.csv) and the figures."""

    rows, figs = [], []
    for k in present_kinds(df):
        curves_k = []
        for cond, direction, size, walked in size_rows(df, k):
            g = pd.DataFrame({"size": np.round(size, 9), "walked": np.asarray(walked)})
            c = g.groupby("size").walked.agg(["sum", "count"]).reset_index()
            lo, hi = wilson(c["sum"].to_numpy(), c["count"].to_numpy())
            lab = policy_label(cond)
            for s, kk, n, a, b in zip(c["size"], c["sum"], c["count"], lo, hi, strict=True):
                rows.append(
                    {
                        "perturbation": k.name,
                        "direction": direction,
                        "size_unit": k.unit,
                        "condition": lab,
                        **cond,
                        "size": s,
                        "n": int(n),
                        "walked": int(kk),
                        "p_walk": kk / n,
                        "ci_low": a,
                        "ci_high": b,
                    }
                )
            curves_k.append((direction, lab, c["size"].to_numpy(), c["sum"] / c["count"], lo, hi))
        dirs = sorted({d for d, *_ in curves_k})
        if not dirs:
            continue
        labels = sorted({lab for _, lab, *_ in curves_k})
        color = {lab: policy_color(lab, labels) for lab in labels}
        fig, axes = plt().subplots(
            1, len(dirs), figsize=(5.5 * len(dirs), 4.2), sharey=True, squeeze=False
        )
        for ax, dname in zip(axes[0], dirs, strict=True):
            for d_, lab, x, y, lo, hi in sorted(curves_k, key=lambda c: c[1]):
                if d_ != dname:
                    continue
                err = [np.clip(y - lo, 0, None), np.clip(hi - y, 0, None)]
                ax.errorbar(x, y, yerr=err, fmt="o-", ms=3, lw=1, capsize=1.5, color=color[lab])
            ax.set_xlabel(f"size ({k.unit})" + ("" if dname == "-" else f", {dname}"))
            ax.set_ylim(-0.05, 1.05)
        axes[0][0].set_ylabel("P(walk)")
        # deferred: loads PIL, matplotlib
        from matplotlib.lines import Line2D

        fig.legend(
            handles=[Line2D([], [], color=color[lab], marker="o", label=lab) for lab in labels],
            loc="lower center",
            ncol=(ncol := max(1, min(3, len(dirs), len(labels)))),
            fontsize=10,
            frameon=False,
        )
        fig.tight_layout(rect=(0, 0.07 * (1 + (len(labels) - 1) // ncol), 1, 1))
        n_ph = df.onset_phase.nunique()
        name = save(fig, out, f"policy_{k.name}", svg=True)
        cap = (
            f"{k.name.replace('_', ' ')}: P(walk) against the size, per direction, for each "
            f"controller condition (one colour each; no modulation black). A point is the "
            f"fraction of the {n_ph} onset phases still walking, its bar the 95 % Wilson "
            f"interval. {source}."
        )
        figs.append(
            Figure(name, "policy", f"{k.name.replace('_', ' ')}: survival by policy", cap, True)
        )
    return pd.DataFrame(rows), figs


def fig_kinds(est: pd.DataFrame, out: Path, source: str) -> list[Figure]:
    """Per perturbation kind other than the push: s50 (the size half the onset phases
    survive, 95 % interval) against phi_m, one line per direction and window."""
    figs = []
    for kind, g in est[est.perturbation != "push"].groupby("perturbation", sort=True):
        fig, ax = plt().subplots(figsize=(8.4, 4))
        keys = [c for c in ("direction", WINDOW) if c in g]
        for key, h in g.groupby(keys, sort=True):
            key = key if isinstance(key, tuple) else (key,)
            h = h.sort_values("phi_m_rad")
            lab = ", ".join(
                (
                    "window rest of run"
                    if k == WINDOW and is_held(v)
                    else f"window {v:g} s"
                    if k == WINDOW
                    else str(v)
                )
                for k, v in zip(keys, key, strict=True)
                if v != "-"
            )
            y = h.s50.where(h.fit != "all_walk", h.s50_ci_low)
            lo = (y - h.s50_ci_low).clip(lower=0).fillna(0)
            hi = (h.s50_ci_high - y).clip(lower=0).replace(np.inf, 0).fillna(0)
            col = DIRECTION_COLORS.get(str(key[0])) if keys[0] == "direction" else None
            ls = ":" if WINDOW in keys and is_held(key[-1]) else "-"
            ax.errorbar(
                h.phi_m_rad / PI,
                y,
                yerr=[lo, hi],
                fmt="o",
                ls=ls,
                ms=3,
                capsize=2,
                label=lab,
                color=col,
            )
            cens = h.fit == "all_walk"
            if cens.any():
                ax.plot(h.phi_m_rad[cens] / PI, y[cens], "^", color="k", ms=7)
        unit = g.size_unit.iloc[0]
        ax.set_xlabel("φ$_m$ / π (held from onset for the window)")
        ax.set_ylabel(f"s50 ({unit})")
        ax.legend(fontsize=10, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        fig.tight_layout()
        name = save(fig, out, f"kind_{kind}", svg=True)
        size = "|F|" if unit == "N" else "1 − ankle scale" if "ankle" in kind else "|size|"
        cap = (
            f"{kind.replace('_', ' ')}: s50, the size ({size}, {unit}) that half the onset "
            "phases survive, against φ_m, per direction (forward vermillion, backward blue) "
            "and φ_m window (dotted: held for the rest of the run). Bars: the interval over "
            "onset phases (terrain seeds on rough ground; its coverage: thresholds.csv's "
            f"ci_level); ▲: every size survived, s50 above the mark. {source}."
        )
        figs.append(Figure(name, "kinds", f"{kind.replace('_', ' ')}: s50 against φ_m", cap, True))
    return figs


def fig_kind_maps(df: pd.DataFrame, out: Path, source: str) -> list[Figure]:
    """Per perturbation kind other than the push and per window: P(walk) over the kind's
    signed size x phi_m, the onset phases pooled (the unperturbed walkers are size 0)."""

    kinds = kind_of(df)
    figs = []
    for k in KINDS:
        if k.name == "push" or not (kinds == k.name).any():
            continue
        mine = df[(kinds == k.name) | (kinds == "none")]
        for win in np.sort(mine.window_s.unique()):
            g = mine[mine.window_s == win].assign(phi_m_over_pi=lambda d: d.phi_m_rad / PI)
            if g[k.column].nunique() < 2 or g.phi_m_over_pi.nunique() < 2:
                continue
            fig, ax = plt().subplots(figsize=(7.5, 3.8))
            im = pwalk_map(ax, g, k.column, "phi_m_over_pi", yfmt=lambda v: f"{v:.2f}")
            wtxt = "held for the rest of the run" if is_held(win) else f"for {win:g} s"
            ax.set_xlabel(label(k.column))
            ax.set_ylabel("φ$_m$ / π")
            fig.colorbar(im, ax=ax, label="P(walk)")
            fig.tight_layout()
            tag = "held" if is_held(win) else f"{win:g}s"
            name = save(fig, out, f"kind_map_{k.name}_{tag}", svg=True)
            cap = (
                f"P(walk) over {k.name.replace('_', ' ')} size × φ_m, φ_m {wtxt}: each cell "
                f"is the fraction of its {g.onset_phase.nunique()} onset phases still walking "
                f"(0 dark, 1 yellow; size 0: the unperturbed walkers). {source}."
            )
            title = f"P(walk) under {k.name.replace('_', ' ')}, φ_m {wtxt}"
            figs.append(Figure(name, "kinds", title, cap, svg=True))
    return figs


def _cell(v) -> str:
    """A table cell: '–' where the condition does not apply to the row's kind."""
    if isinstance(v, str):
        return v
    return "–" if pd.isna(v) else f"{v:g}"


def kinds_html(best: pd.DataFrame) -> str:
    """The table kind x best phi_m x gain, and what its signs say."""
    if best.empty:
        return ""
    win = WINDOW  # its column
    # the other conditions each row is taken per (a gust's period, params.*, ...): shown
    conds = [c for c in axis_columns(best.columns) if c != win]
    shown = {c: best[c].map(_cell) for c in conds}
    t = best.assign(
        **shown,
        window=np.where(is_held(best[win]), "rest of run", best[win].map("{:g} s".format)),
        best_phi_m=(best.best_phi_m_rad / PI).map("{:.2f}π".format),
        s50_unmod=best.s50_unmodulated.map("{:.3g}".format),
        s50_at_best=[
            f"{'≥ ' if c else ''}{v:.3g}"
            for v, c in zip(best.s50_best, best.best_censored, strict=True)
        ],
        modulation=best.modulation_sign.map(
            {1: "more flexed", -1: "more extended", 0: "none helps"}
        ),
    )[
        [
            "perturbation",
            "direction",
            "window",
            *conds,
            "size_unit",
            "s50_unmod",
            "best_phi_m",
            "s50_at_best",
            "gain",
            "disjoint",
            "modulation",
        ]
    ]
    return (
        "<h3>One strategy against several perturbations</h3><p>Per perturbation kind, "
        "direction and φ_m window: the tolerated size s50 unmodulated and at the best φ_m, "
        "the gain and whether the two intervals (coverage in thresholds.csv) are disjoint (all in "
        "<a href='perturbations.csv'>perturbations.csv</a>; every s50 in thresholds.csv "
        "with its <code>perturbation</code> and <code>size_unit</code>). The seed's "
        "'consistent strategy' predicts a more extended knee when the body is sped up "
        "(forward) and a more flexed one when it is slowed.</p>"
        + t.to_html(index=False, escape=True, float_format=lambda x: f"{x:.3g}")
    )
