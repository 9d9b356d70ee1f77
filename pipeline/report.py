"""The report stage: robustness heatmaps, threshold tables and the paper's Fig. 3, as HTML.

`write_report` only reads: the Parquet dataset, its provenance, and the Fig. 3 walkers the
sweep traced (``_fig3.parquet``). Robustness is a probability over the onset phases: per
condition (every swept axis but the force and the phase,
`analysis.thresholds.condition_columns`) it reports survival curves with Wilson intervals and
f50 with a profile interval (`analysis.survival`), and the figures are drawn once per
combination of the swept facet axes (model reading, window, ``params.*``): nothing is
pooled. Each figure is drawn only when the dataset's axes support it. The HTML references
its PNG/SVG files by relative path and needs no network.
"""

from __future__ import annotations

import html
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from kernels.layout import is_held
from kernels.params import PI, Params

from . import store
from .analysis.perturbations import best_modulation, kind_of, present_kinds, size_estimates
from .analysis.survival import curves
from .analysis.thresholds import (
    PAPER,
    boundary_walkers,
    condition_columns,
    largest_survived,
    thresholds_table,
)
from .axes import DEFAULTS, PARAM_PREFIX, label, phi_normal_default
from .classify import OUTCOMES

# Okabe-Ito, colour-blind safe
COLORS = {
    "walking": "#009E73",
    "fell_forward": "#D55E00",
    "fell_backward": "#0072B2",
    "stopped": "#E69F00",
    "diverged": "#000000",
}


def _pi(x: float) -> str:
    return f"{x / PI:.2f}π"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["svg.hashsalt"] = "flexwalk"  # stable SVG ids: same data, same file
    import matplotlib.pyplot as plt

    return plt


def _heat(ax, g: pd.DataFrame, xcol: str, ycol: str, xfmt=None, yfmt=None):
    """Categorical outcome map of g over (xcol, ycol); cells with mixed outcomes show the
    most common one."""
    from matplotlib.colors import ListedColormap

    xs, ys = np.sort(g[xcol].unique()), np.sort(g[ycol].unique())
    code = {o: k for k, o in enumerate(OUTCOMES)}
    grid = np.full((len(ys), len(xs)), np.nan)
    mode = g.groupby([ycol, xcol], observed=True).outcome.agg(
        lambda s: s.astype(str).mode().iloc[0]
    )
    for (yv, xv), o in mode.items():
        grid[np.searchsorted(ys, yv), np.searchsorted(xs, xv)] = code[o]
    cmap = ListedColormap([COLORS[o] for o in OUTCOMES])
    ax.imshow(
        grid,
        origin="lower",
        aspect="auto",
        cmap=cmap,
        vmin=-0.5,
        vmax=len(OUTCOMES) - 0.5,
        interpolation="nearest",
    )
    _ticks(ax.set_xticks, ax.set_xticklabels, xs, xfmt)
    _ticks(ax.set_yticks, ax.set_yticklabels, ys, yfmt)


def _ticks(set_ticks, set_labels, vals, fmt, max_ticks=9):
    step = max(1, int(np.ceil(len(vals) / max_ticks)))
    idx = np.arange(0, len(vals), step)
    set_ticks(idx)
    set_labels([fmt(vals[i]) if fmt else f"{vals[i]:g}" for i in idx], fontsize=7)


def _legend(fig):
    from matplotlib.patches import Patch

    fig.legend(
        handles=[Patch(color=COLORS[o], label=o.replace("_", " ")) for o in OUTCOMES],
        loc="lower center",
        ncol=5,
        fontsize=8,
        frameon=False,
    )


def _save(fig, out: Path, name: str, svg: bool = False) -> list[str]:
    files = [f"{name}.png"]
    fig.savefig(out / files[0], dpi=110)
    if svg:
        files.append(f"{name}.svg")
        fig.savefig(out / files[1], metadata={"Date": None})
    _plt().close(fig)
    return files


def _pwalk_map(ax, g: pd.DataFrame, xcol: str, ycol: str, yfmt=None):
    """Fraction walking over (xcol, ycol), pooled over every other axis (onset phases)."""
    xs, ys = np.sort(g[xcol].unique()), np.sort(g[ycol].unique())
    frac = g.assign(w=g.outcome == "walking").groupby([ycol, xcol], observed=True).w.mean()
    grid = np.full((len(ys), len(xs)), np.nan)
    for (yv, xv), v in frac.items():
        grid[np.searchsorted(ys, yv), np.searchsorted(xs, xv)] = v
    im = ax.imshow(
        grid,
        origin="lower",
        aspect="auto",
        cmap="viridis",
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
    )
    _ticks(ax.set_xticks, ax.set_xticklabels, xs, None)
    _ticks(ax.set_yticks, ax.set_yticklabels, ys, yfmt)
    return im


def fig_pwalk_maps(
    df: pd.DataFrame, out: Path, tag: str = "", title: str = ""
) -> list[tuple[str, str]]:
    """P(walk) over force x phi_m, the onset phases pooled; one figure per push duration."""
    if df.force_N.nunique() < 2 or df.phi_m_rad.nunique() < 2:
        return []
    plt = _plt()
    figs = []
    n_ph = df.onset_phase.nunique()
    for dur in np.sort(df.push_duration_s.unique()):
        g = df[df.push_duration_s == dur]
        fig, ax = plt.subplots(figsize=(8, 4.2))
        im = _pwalk_map(ax, g, "force_N", "phi_m_over_pi", yfmt=lambda v: f"{v:.2f}")
        ax.set_xlabel("push force (N), forward positive")
        ax.set_ylabel("φ$_m$ / π")
        ax.set_title(
            f"P(walk), {dur:g} s push: fraction of {n_ph} onset phases still walking", fontsize=10
        )
        fig.colorbar(im, ax=ax, label="P(walk)")
        fig.tight_layout()
        name = f"pwalk_force_phim_dur{dur:g}{tag}"
        figs.append(
            (
                _save(fig, out, name, svg=True)[0],
                f"P(walk) over force × φ_m, {dur:g} s push (over {n_ph} onset phases){title}",
            )
        )
    return figs


def _paper_conditions(th: pd.DataFrame) -> list[tuple[str, str, float]]:
    """The paper's conditions present in `th`: (label, direction, phi_m rad)."""
    out = []
    for lab, direction, phim, _, _ in PAPER:
        if ((th.direction == direction) & np.isclose(th.phi_m_rad, phim * PI)).any():
            out.append((lab, direction, phim * PI))
    return out


def _default_duration(t: pd.DataFrame):
    d0 = DEFAULTS["push_duration_s"]
    if t.empty:
        return None
    return d0 if (t.push_duration_s == d0).any() else float(np.sort(t.push_duration_s.unique())[0])


def fig_survival(
    cv: pd.DataFrame, th: pd.DataFrame, out: Path, tag: str = "", title: str = ""
) -> list[tuple[str, str]]:
    """Survival curves P(walk | |F|) with Wilson 95 % bands and the logistic fit, for the
    paper's conditions at the default push duration."""
    dur = _default_duration(th)
    if dur is None:
        return []
    t, c = th[th.push_duration_s == dur], cv[cv.push_duration_s == dur]
    conds = _paper_conditions(t)
    if not conds or c.force_N.nunique() < 3:
        return []
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.4))
    colors = ["#D55E00", "#009E73", "#56B4E9", "#0072B2"]
    for (lab, direction, phim), col in zip(conds, colors, strict=False):
        sel = (c.direction == direction) & np.isclose(c.phi_m_rad, phim)
        k = c[sel].sort_values("force_N")
        fit = t[(t.direction == direction) & np.isclose(t.phi_m_rad, phim)].iloc[0]
        ax.fill_between(k.force_N, k.p_low, k.p_high, color=col, alpha=0.2, lw=0)
        ax.plot(k.force_N, k.p_walk, "o", ms=2.5, color=col, label=f"{lab}: f50 = {_f50_text(fit)}")
        if fit.fit == "logit":
            f = np.linspace(k.force_N.min(), k.force_N.max(), 400)
            ax.plot(f, 1 / (1 + np.exp(-fit.slope_per_N * (f - fit.f50_N))), "-", color=col, lw=1)
    ax.axhline(0.5, color="0.6", lw=0.6, ls=":")
    ax.set_xlabel("push force |F| (N)")
    ax.set_ylabel("P(walk)")
    ax.set_ylim(-0.03, 1.03)
    ax.set_title(
        f"Survival curves, {dur:g} s push (points: fraction over onset phases; band: "
        "Wilson 95 %; line: logistic fit)",
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return [
        (
            _save(fig, out, f"survival{tag}", svg=True)[0],
            f"Survival curves for the paper's conditions{title}",
        )
    ]


def fig_f50(th: pd.DataFrame, out: Path, tag: str = "", title: str = "") -> list[tuple[str, str]]:
    """f50 against phi_m per direction: the 95 % interval as error bars, f90-f10 as a band."""
    dur = _default_duration(th)
    if dur is None or th.phi_m_rad.nunique() < 2:
        return []
    plt = _plt()
    t = th[th.push_duration_s == dur]
    fig, ax = plt.subplots(figsize=(7.5, 4.4))
    for direction, col in (
        ("forward", COLORS["fell_forward"]),
        ("backward", COLORS["fell_backward"]),
    ):
        g = t[t.direction == direction].sort_values("phi_m_rad")
        if g.empty:
            continue
        x = g.phi_m_rad.to_numpy() / PI
        f50 = g.f50_N.to_numpy()
        lo = np.clip(g.f50_ci_low_N.to_numpy(), 0, None)
        hi = g.f50_ci_high_N.to_numpy()
        hi = np.where(np.isfinite(hi), hi, np.nan)
        ax.fill_between(x, g.f90_N, g.f10_N, color=col, alpha=0.15, lw=0)
        yerr = [np.maximum(np.nan_to_num(f50 - lo), 0), np.maximum(np.nan_to_num(hi - f50), 0)]
        ax.errorbar(
            x,
            f50,
            yerr=yerr,
            fmt="-o",
            ms=3,
            color=col,
            capsize=2,
            label=f"{direction}: f50, 95 % interval",
        )
        cens = g.fit == "all_walk"
        if cens.any():
            ax.plot(
                x[cens],
                g.f50_ci_low_N[cens],
                "^",
                color=col,
                ms=6,
                label=f"{direction}: all survived (f50 above)",
            )
    for lab, direction, phim, f, _ in PAPER:
        if f is None:
            continue
        col = COLORS["fell_forward"] if direction == "forward" else COLORS["fell_backward"]
        ax.plot([phim], [f], marker="*", ms=13, ls="none", color=col, markeredgecolor="k")
        right = phim > 0.06  # labels near the right edge go to the left of their star
        ax.annotate(
            f"Ohgane et al. 2005: {lab}",
            (phim, f),
            fontsize=7,
            xytext=(-6 if right else 4, 4),
            textcoords="offset points",
            ha="right" if right else "left",
        )
    ax.set_xlabel("φ$_m$ / π")
    ax.set_ylabel("f50: force that half the onset phases survive (N)")
    ax.set_title(f"Robustness against φ$_m$, {dur:g} s push (band: f90 to f10)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    cap = f"f50 against φ_m{title}"
    unpushed = t[(t.f50_N <= 0) | (t.fit == "all_fall")]
    if not unpushed.empty:  # f50 = 0: the walker falls without a push (outside the band)
        cap += (
            f" (f50 = 0 N at φ_m = {', '.join(_pi(v) for v in sorted(set(unpushed.phi_m_rad)))}: "
            "there even unpushed walkers fall, φ_m being beyond the walking band)"
        )
    return [(_save(fig, out, f"f50{tag}", svg=True)[0], cap)]


def _f50_text(r) -> str:
    """f50 [low, high] N, or what the fit found instead."""
    if r.fit == "all_walk":
        return f"> {r.f50_ci_low_N:g} N (all survived)"
    if r.fit == "all_fall":
        return f"< {r.f50_ci_high_N:g} N (all fell)"
    if not np.isfinite(r.f50_N):
        return "n/a"
    hi = f"{r.f50_ci_high_N:.1f}" if np.isfinite(r.f50_ci_high_N) else "∞"
    lo = f"{r.f50_ci_low_N:.1f}" if np.isfinite(r.f50_ci_low_N) else "−∞"
    sharp = ", sharp" if r.fit == "separated" else ""
    return f"{r.f50_N:.1f} N [{lo}, {hi}{sharp}]"


def fig_phase(
    df: pd.DataFrame, out: Path, best_phim: float | None, tag: str = "", title: str = ""
) -> list[tuple[str, str]]:
    if df.onset_phase.nunique() < 2 or df.force_N.nunique() < 2:
        return []
    plt = _plt()
    normal = phi_normal_default()
    conds = [("normal φ_c", normal)] + ([("best φ_m", best_phim)] if best_phim is not None else [])
    conds = [(lab, v) for lab, v in conds if np.isclose(df.phi_m_rad, v).any()]
    if not conds:
        return []
    fig, axes = plt.subplots(1, len(conds), figsize=(5 * len(conds), 3.6), squeeze=False)
    for ax, (lab, v) in zip(axes[0], conds, strict=True):
        g = df[np.isclose(df.phi_m_rad, v)]
        _heat(ax, g, "force_N", "onset_phase")
        ax.set_title(f"{lab} = {_pi(v)}", fontsize=9)
        ax.set_xlabel("push force (N)")
        ax.set_ylabel("onset phase (cycle)")
    _legend(fig)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return [
        (
            _save(fig, out, f"force_phase{tag}")[0],
            f"Where in the gait cycle a push is most dangerous{title}",
        )
    ]


def fig_duration(
    df: pd.DataFrame, out: Path, tag: str = "", title: str = ""
) -> list[tuple[str, str]]:
    """P(walk) over force x push duration at the normal phi_c (the impulse view)."""
    if df.push_duration_s.nunique() < 2 or df.force_N.nunique() < 2:
        return []
    plt = _plt()
    normal = phi_normal_default()
    g = df[np.isclose(df.phi_m_rad, normal)] if np.isclose(df.phi_m_rad, normal).any() else df
    fig, ax = plt.subplots(figsize=(7, 3.6))
    im = _pwalk_map(ax, g, "force_N", "push_duration_s")
    ax.set_xlabel("push force (N)")
    ax.set_ylabel("push duration (s)")
    ax.set_title("P(walk) over force × duration, unmodulated (onset phases pooled)", fontsize=9)
    fig.colorbar(im, ax=ax, label="P(walk)")
    fig.tight_layout()
    return [(_save(fig, out, f"force_duration{tag}")[0], f"Force × push duration{title}")]


def fig_fall_time(
    df: pd.DataFrame, out: Path, tag: str = "", title: str = ""
) -> list[tuple[str, str]]:
    fell = df[df.t_fall_s.notna()]
    if fell.empty:
        return []
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    t_after = fell.t_fall_s - fell.onset_s
    for o in ("fell_forward", "fell_backward"):
        x = t_after[fell.outcome == o]
        if len(x):
            ax.hist(x, bins=40, alpha=0.7, color=COLORS[o], label=o.replace("_", " "))
    ax.set_xlabel("time of fall after push onset (s)")
    ax.set_ylabel("walkers")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return [(_save(fig, out, f"fall_time{tag}")[0], f"Fall time after push onset{title}")]


def fig_paper3(out: Path, traces: pd.DataFrame, model: str, prov: dict) -> list[tuple[str, str]]:
    """Fig. 3a-d from the walkers the sweep recorded (``_fig3.parquet``): unmodulated and
    modulated walkers under the same push, for one model reading. Nothing is simulated."""
    from .analysis.thresholds import FIG3_PANELS as PANELS
    from .draw import draw_knee, draw_sticks, walker_summary

    plt = _plt()
    p = prov.get("models", {}).get(model, {}).get("params", {})
    seg = Params()  # the reading's own lengths, else the seed's (B.1)
    lengths = tuple(p.get(k, getattr(seg, k)) for k in ("l1", "l2", "l3", "l4"))
    mine = traces[traces.model == model]
    tag_model = "" if traces.model.nunique() == 1 else f"_{_slug(model)}"
    figs = []
    for tag, _, phim in PANELS:
        panel = mine[mine.panel == tag]
        if panel.empty:
            continue
        force = float(panel.force_N.iloc[0])
        fig, axes = plt.subplots(3, 1, figsize=(11, 8.5), gridspec_kw={"height_ratios": [1, 1, 1]})
        axes[0].sharex(axes[1])  # the two walkers on one x range
        for ax, modulated in ((axes[0], False), (axes[1], True)):
            tr = panel[panel.modulated == modulated]
            summ = walker_summary(tr)
            on, pm = summ["push"]["onset_s"], summ["push"]["phi_m_rad"]
            lab = (
                f"φ_m = {_pi(pm)} for {summ['push']['window_s']:g} s"
                if modulated
                else f"φ_c = {_pi(summ['phi_normal_rad'])} throughout"
            )
            seg = tr[(tr.t_s >= on - 1.0) & (tr.t_s <= on + 4.0)]
            draw_sticks(ax, seg, summ, every_s=0.08, lengths=lengths)
            dur = summ["push"]["duration_s"]
            ax.set_title(f"{force:+.0f} N for {dur:g} s, {lab}: {summ['outcome']}", fontsize=9)
            if modulated:
                draw_knee(axes[2], tr[(tr.t_s >= on - 2.0) & (tr.t_s <= on + 5.0)], summ)
        axes[2].set_title(
            "knee angle of leg A, modulated walker (● at BSP, dotted φ_c)", fontsize=9
        )
        from matplotlib.lines import Line2D

        axes[0].legend(
            handles=[
                Line2D([], [], color="tab:blue", label="leg A"),
                Line2D([], [], color="tab:orange", label="leg B"),
                Line2D([], [], color="k", label="push onset"),
            ],
            fontsize=7,
            loc="upper left",
        )
        fig.tight_layout()
        figs.append(
            (
                _save(fig, out, f"fig3{tag}{tag_model}")[0],
                f"Fig. 3{tag.replace('_', '–')} ({model}): {force:+.0f} N push, unmodulated vs "
                f"φ_m = {_pi(phim)}; the force is the paper's 150 N, or less: the largest the "
                "modulated walker survived in this sweep at the first onset phase, 0.5 s push",
            )
        )
    return figs


def _val(v) -> str:
    return f"{v:g}" if isinstance(v, float | np.floating) else str(v)


def _slug(v) -> str:
    return "".join(ch if ch.isalnum() or ch in "-._" else "-" for ch in str(v))


def facet_columns(df: pd.DataFrame) -> list[str]:
    """Swept axes that the figures are drawn apart for (never pooled): the model reading,
    the window and any ``params.*`` axis, where the dataset has more than one value."""
    cols = ["model", "window_s"] + sorted(c for c in df.columns if c.startswith(PARAM_PREFIX))
    return [c for c in cols if c in df.columns and df[c].nunique() > 1]


def _facet_groups(df: pd.DataFrame, facets: list[str]) -> list[tuple[dict, pd.DataFrame]]:
    if not facets:
        return [({}, df)]
    return [
        (dict(zip(facets, k if isinstance(k, tuple) else (k,), strict=True)), g)
        for k, g in df.groupby(facets, observed=True, sort=True)
    ]


def summary_table(th: pd.DataFrame, facets: list[str] | None = None) -> pd.DataFrame:
    """The paper's conditions, paper against flexwalk: f50 with its 95 % interval, and the
    strict threshold; one row per condition and combination of the facet axes."""
    rows = []
    if th.empty or "direction" not in th:
        return pd.DataFrame({"condition": ["no pushes in this sweep"]})
    dur = _default_duration(th)
    for key, tg in _facet_groups(th, facets or []):
        for label_, direction, phim, f, note in PAPER:
            t = tg[
                (tg.direction == direction)
                & np.isclose(tg.phi_m_rad, phim * PI)
                & (tg.push_duration_s == dur)
            ]
            paper = f"< {f:g} N ({note})" if f is not None else note
            if t.empty:
                ours, strict = "not in this sweep", ""
            else:
                r = t.iloc[0]
                ours = _f50_text(r)
                cens = "≥ " if r.censored else ""
                strict = f"{cens}{r.largest_survived_N:g} N (upper edge {r.upper_edge_N:g} N)"
            rows.append(
                {
                    **{label(c): _val(v) for c, v in key.items()},
                    "condition": label_,
                    "paper (largest survived)": paper,
                    "flexwalk f50 [95 % interval]": ours,
                    "flexwalk strict threshold": strict,
                }
            )
    return pd.DataFrame(rows)


def threshold_pivot(th: pd.DataFrame, facets: list[str]) -> pd.DataFrame:
    """f50 [interval] per phi_m (rows) and direction x push duration (columns)."""
    if th.empty:
        return th
    t = th.assign(
        **{
            "φ_m / π": (th.phi_m_rad / PI).round(3),
            "f50 [95 %]": [_f50_text(r) for r in th.itertuples()],
        }
    )
    cols = [*facets, "φ_m / π"]
    return t.pivot_table(
        index=cols, columns=["direction", "push_duration_s"], values="f50 [95 %]", aggfunc="first"
    )


def replay_command(results: str | Path, walker_id: int) -> str:
    """The shell command that re-runs one walker of the dataset `results`."""
    return f"flexwalk replay {results} {int(walker_id)}"


def default_report_dir(results: str | Path) -> Path:
    """reports/NAME beside the working directory, NAME the dataset directory's name."""
    return Path("reports") / Path(results).resolve().name


def write_report(
    results: str | Path,
    out: str | Path | None = None,
    *,
    allow_partial: bool = False,
    quiet: bool = True,
) -> Path:
    """Write index.html and its figures for the dataset in `results`; only reads the dataset
    (and the Fig. 3 walkers the sweep recorded). An unfinished dataset is refused unless
    `allow_partial`, and then every page says "partial: k of n walkers". Returns the HTML
    path."""
    status = store.require_dataset(results, allow_partial=allow_partial)
    df = store.read_dataset(results)
    prov = store.provenance(results)
    name = prov.get("sweep_name") or Path(results).name
    out = Path(out or default_report_dir(results))
    if store.is_inside(out, results):
        raise store.StoreError(f"{out}: inside the dataset {results}; write the report elsewhere")
    held = store.dataset_holding(out)
    if held is not None:
        raise store.StoreError(
            f"{out}: inside another flexwalk dataset ({held}); a report there would break "
            "that dataset's readers; write the report elsewhere"
        )
    out.mkdir(parents=True, exist_ok=True)
    if not quiet:
        print(f"report: {len(df)} walkers -> {out}", file=sys.stderr)
    df["outcome"] = df.outcome.astype(str)
    full = df
    kinds = kind_of(df)
    other = [k for k in present_kinds(df) if k.name != "push"]
    if other:  # the push's figures and table read the push walkers (and the unperturbed)
        df = df[kinds.isin(["push", "none"])].copy()
        for k in other:
            df = df.drop(columns=[k.column])
    facets = facet_columns(df)
    cond = condition_columns(df)
    cond = [c for c in cond if df[c].nunique() > 1 or c in ("push_duration_s", "phi_m_rad")]
    by = facets + [c for c in ("push_duration_s", "phi_m_rad") if c in cond]
    by += [c for c in cond if c not in by and df[c].nunique() > 1]
    th = thresholds_table(df, by)
    cv = curves(df, by)
    per_phase = largest_survived(df, [*by, "onset_phase"])
    figs = []
    # the push figures need pushes (a sweep of other kinds only has none)
    for key, g in _facet_groups(df, facets) if not th.empty else []:
        tag = "".join(
            f"_{_slug(c.replace(PARAM_PREFIX, ''))}-{_slug(_val(v))}" for c, v in key.items()
        )
        title = "".join(f", {label(c)} = {_val(v)}" for c, v in key.items())
        tg, cg, pg = th, cv, per_phase
        for c, v in key.items():
            tg, cg, pg = tg[tg[c] == v], cg[cg[c] == v], pg[pg[c] == v]
        best_phim = None
        if not tg.empty and (tg.direction == "forward").any():
            fw = tg[tg.direction == "forward"].groupby("phi_m_rad").f50_N.max()
            best_phim = float(fw.idxmax()) if fw.notna().any() else None
        figs += fig_survival(cg, tg, out, tag, title)
        figs += fig_f50(tg, out, tag, title)
        figs += fig_pwalk_maps(g, out, tag, title)
        figs += fig_phase(g, out, best_phim, tag, title)
        figs += fig_duration(g, out, tag, title)
        figs += fig_fall_time(g, out, tag, title)
    traces = store.read_fig3(results)
    if traces is not None:
        for model in sorted(traces.model.unique()):
            figs += fig_paper3(out, traces, model, prov)
    table = summary_table(th, facets)
    counts = df.outcome.value_counts().reindex(list(OUTCOMES), fill_value=0)
    pert_html = ""
    th_out = th.assign(
        perturbation="push",
        size_unit="N",
        size_50=th.get("f50_N"),
        size_50_ci_low=th.get("f50_ci_low_N"),
        size_50_ci_high=th.get("f50_ci_high_N"),
    )
    if other:
        est = size_estimates(full)
        best = best_modulation(est, phi_normal_default())
        figs += fig_kinds(est, out)
        figs += fig_kind_maps(full, out)
        rest = est[est.perturbation != "push"].rename(
            columns={
                "s50": "size_50",
                "s50_ci_low": "size_50_ci_low",
                "s50_ci_high": "size_50_ci_high",
            }
        )
        th_out = pd.concat([th_out, rest], ignore_index=True)
        best.to_csv(out / "perturbations.csv", index=False)
        pert_html = _kinds_html(best)
    if "phi_c_policy" in full and full.phi_c_policy.nunique() > 1:
        pol, pfigs = fig_policy_curves(full, out)
        pol.to_csv(out / "policy_curves.csv", index=False)
        figs += pfigs
    bw = boundary_walkers(df, th, by)
    if not bw.empty:
        bw = bw.assign(replay=[replay_command(results, i) for i in bw.walker_id])
        bw.to_csv(out / "boundary_walkers.csv", index=False)
    th_out.to_csv(out / "thresholds.csv", index=False)
    cv.to_csv(out / "survival_curves.csv", index=False)
    svgs = {p.name for p in out.glob("*.svg")}
    page = _html(
        name,
        full,
        prov,
        table,
        counts,
        figs,
        threshold_pivot(th, facets),
        status,
        svgs,
        pert_html,
        _boundary_html(bw),
    )
    path = out / "index.html"
    path.write_text(page)
    return path


def _policy_label(cond: dict) -> str:
    """'no modulation', 'window, phi_m = X pi (w)' or 'speed, gain g' for a condition."""
    if cond.get("phi_c_policy") == "speed":
        g, slow = cond.get("speed_gain", 0.0), cond.get("speed_gain_slow")
        gains = f"{g:g}" if slow is None or slow == g else f"{g:g} (slower: {slow:g})"
        clamp = ""
        if "phi_c_min_rad" in cond or "phi_c_max_rad" in cond:
            lo = cond.get("phi_c_min_rad", DEFAULTS["phi_c_min"])
            hi = cond.get("phi_c_max_rad", DEFAULTS["phi_c_max"])
            clamp = f", clamp [{lo / PI:.3g}π, {hi / PI:.3g}π]"
        return f"speed policy, gain {gains} rad/(m/s){clamp}"
    phim = cond.get("phi_m_rad", phi_normal_default())
    if np.isclose(phim, phi_normal_default()):
        return "no modulation"
    w = cond.get("window_s", DEFAULTS["window_s"])
    return f"window, φ_m = {_pi(phim)} ({'held' if is_held(w) else f'{w:g} s'})"


def fig_policy_curves(df: pd.DataFrame, out: Path) -> tuple[pd.DataFrame, list[tuple[str, str]]]:
    """Per perturbation kind and direction, the survival curve (fraction of onset phases that
    walk, with its 95 % Wilson interval, against the size) of every controller condition:
    no modulation, the window policy at each phi_m, the speed policy at each gain. Returns
    the curves as a table (policy_curves.csv) and the figures."""
    from .analysis.perturbations import size_rows
    from .analysis.survival import wilson

    plt = _plt()
    rows, figs = [], []
    for k in present_kinds(df):
        curves_k = []
        for cond, direction, size, walked in size_rows(df, k):
            g = pd.DataFrame({"size": np.round(size, 9), "walked": np.asarray(walked)})
            c = g.groupby("size").walked.agg(["sum", "count"]).reset_index()
            lo, hi = wilson(c["sum"].to_numpy(), c["count"].to_numpy())
            lab = _policy_label(cond)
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
        color = {lab: f"C{i % 10}" for i, lab in enumerate(labels)}  # one colour per policy
        fig, axes = plt.subplots(1, len(dirs), figsize=(5.5 * len(dirs), 3.8), squeeze=False)
        for ax, dname in zip(axes[0], dirs, strict=True):
            for d_, lab, x, y, lo, hi in sorted(curves_k, key=lambda c: c[1]):
                if d_ != dname:
                    continue
                ax.plot(x, y, "o-", ms=3, label=lab, color=color[lab])
                ax.fill_between(x, lo, hi, color=color[lab], alpha=0.15, lw=0)
            ax.set_xlabel(f"size ({k.unit})" + ("" if dname == "-" else f", {dname}"))
            ax.set_ylabel("fraction of onset phases walking")
            ax.set_ylim(-0.03, 1.03)
            ax.legend(fontsize=7)
        fig.suptitle(
            f"{k.name.replace('_', ' ')}: survival by controller policy "
            "(band: 95 % Wilson interval)",
            fontsize=9,
        )
        fig.tight_layout()
        figs.append(
            (
                _save(fig, out, f"policy_{k.name}", svg=True)[0],
                f"{k.name.replace('_', ' ')}: survival curves of no modulation, the "
                "window policy and the speed policy",
            )
        )
    return pd.DataFrame(rows), figs


def fig_kinds(est: pd.DataFrame, out: Path) -> list[tuple[str, str]]:
    """Per perturbation kind other than the push: s50 (the size half the onset phases
    survive, 95 % interval) against phi_m, one line per direction and window."""
    plt = _plt()
    figs = []
    for kind, g in est[est.perturbation != "push"].groupby("perturbation", sort=True):
        fig, ax = plt.subplots(figsize=(7, 4))
        keys = [c for c in ("direction", "window_s") if c in g]
        for key, h in g.groupby(keys, sort=True):
            key = key if isinstance(key, tuple) else (key,)
            h = h.sort_values("phi_m_rad")
            lab = ", ".join(
                (
                    "window rest of run"
                    if k == "window_s" and is_held(v)
                    else f"window {v:g} s"
                    if k == "window_s"
                    else str(v)
                )
                for k, v in zip(keys, key, strict=True)
                if v != "-"
            )
            y = h.s50.where(h.fit != "all_walk", h.s50_ci_low)
            lo = (y - h.s50_ci_low).clip(lower=0).fillna(0)
            hi = (h.s50_ci_high - y).clip(lower=0).replace(np.inf, 0).fillna(0)
            ax.errorbar(h.phi_m_rad / PI, y, yerr=[lo, hi], fmt="o-", ms=3, capsize=2, label=lab)
            cens = h.fit == "all_walk"
            if cens.any():
                ax.plot(h.phi_m_rad[cens] / PI, y[cens], "^", color="k", ms=7)
        unit = g.size_unit.iloc[0]
        ax.set_xlabel("φ$_m$ / π (held from onset for the window)")
        ax.set_ylabel(f"s50: size half the onset phases survive ({unit})")
        ax.set_title(
            f"{kind.replace('_', ' ')}: tolerated size against φ$_m$ (▲: every size survived)",
            fontsize=9,
        )
        ax.legend(fontsize=7)
        fig.tight_layout()
        figs.append(
            (
                _save(fig, out, f"kind_{kind}", svg=True)[0],
                f"{kind.replace('_', ' ')}: s50 against φ_m (size in {unit}: "
                + ("|F|" if unit == "N" else "1 − ankle scale")
                + ")",
            )
        )
    return figs


def fig_kind_maps(df: pd.DataFrame, out: Path) -> list[tuple[str, str]]:
    """Per perturbation kind other than the push and per window: P(walk) over the kind's
    signed size x phi_m, the onset phases pooled (the unperturbed walkers are size 0)."""
    from .analysis.perturbations import KINDS

    plt = _plt()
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
            fig, ax = plt.subplots(figsize=(7.5, 3.8))
            im = _pwalk_map(ax, g, k.column, "phi_m_over_pi", yfmt=lambda v: f"{v:.2f}")
            wtxt = "held for the rest of the run" if is_held(win) else f"for {win:g} s"
            ax.set_xlabel(f"{k.column} ({k.unit})")
            ax.set_ylabel("φ$_m$ / π")
            ax.set_title(f"P(walk) under {k.name.replace('_', ' ')}, φ$_m$ {wtxt}", fontsize=9)
            fig.colorbar(im, ax=ax, label="P(walk)")
            fig.tight_layout()
            tag = "held" if is_held(win) else f"{win:g}s"
            figs.append(
                (
                    _save(fig, out, f"kind_map_{k.name}_{tag}", svg=True)[0],
                    f"P(walk) over {k.name.replace('_', ' ')} size × φ_m, window {wtxt} "
                    f"(over {g.onset_phase.nunique()} onset phases)",
                )
            )
    return figs


def _kinds_html(best: pd.DataFrame) -> str:
    """The table kind x best phi_m x gain, and what its signs say."""
    if best.empty:
        return ""
    t = best.assign(
        window=np.where(is_held(best.window_s), "rest of run", best.window_s.map("{:g} s".format)),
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
        "<h2>One strategy against several perturbations</h2><p>Per perturbation kind, "
        "direction and φ_m window: the tolerated size s50 unmodulated and at the best φ_m, "
        "the gain and whether the two 95 % intervals are disjoint (all in "
        "<a href='perturbations.csv'>perturbations.csv</a>; every s50 in thresholds.csv "
        "with its <code>perturbation</code> and <code>size_unit</code>). The seed's "
        "'consistent strategy' predicts a more extended knee when the body is sped up "
        "(forward) and a more flexed one when it is slowed.</p>"
        + t.to_html(index=False, escape=True, float_format=lambda x: f"{x:.3g}")
    )


def _rounded(x, digits: int = 6):
    """Floats of a JSON-like object to `digits` significant digits (for reading, not reuse)."""
    if isinstance(x, float):
        return float(f"{x:.{digits}g}")
    if isinstance(x, dict):
        return {k: _rounded(v, digits) for k, v in x.items()}
    if isinstance(x, list):
        return [_rounded(v, digits) for v in x]
    return x


def _grid_text(f: pd.Series) -> str:
    steps = np.unique(np.round(np.diff(np.sort(f.abs().unique())), 6))
    return f"steps of {', '.join(f'{x:g}' for x in steps[:3])} N" if len(steps) else "one force"


def _boundary_html(bw: pd.DataFrame, per_condition: int = 4, max_rows: int = 60) -> str:
    """The walkers nearest each condition's f50, with the command that replays each."""
    if bw.empty:
        return ""
    e = html.escape
    keys = [c for c in bw.columns if c not in BOUNDARY_FIELDS]
    rows = bw.groupby(keys, sort=False, dropna=False).head(per_condition).head(max_rows)
    lines = [
        "<h2>Boundary walkers</h2><p>Per condition and direction, the walking and the "
        "fallen walkers whose force lies nearest its f50: the cases on the boundary. Each "
        "command re-runs that walker bit for bit (<code>--plot FILE.png</code> draws it, "
        "<code>--trace FILE.parquet</code> keeps its trace). All of them are in "
        "<a href='boundary_walkers.csv'>boundary_walkers.csv</a>.</p><table><tr>"
        + "".join(f"<th>{e(label(c))}</th>" for c in keys)
        + "<th>|F| (N)</th><th>phase</th><th>outcome</th><th>replay</th></tr>"
    ]
    for _, r in rows.iterrows():
        cells = "".join(f"<td>{e(_val(r[c]))}</td>" for c in keys)
        lines.append(
            f"<tr>{cells}<td>{abs(r.force_N):g}</td><td>{r.onset_phase:.3f}</td>"
            f"<td>{e(r.outcome)}</td><td><code>{e(r.replay)}</code></td></tr>"
        )
    return "\n".join(lines) + "</table>"


BOUNDARY_FIELDS = (
    "f50_N",
    "walker_id",
    "force_N",
    "onset_phase",
    "outcome",
    "distance_from_f50_N",
    "replay",
)


def _html(
    name, df, prov, table, counts, figs, th, status=None, svgs=(), extra="", boundary=""
) -> str:
    from kernels.params import is_calibrated

    e = html.escape
    banner = []
    if status is not None and not status["complete"]:
        banner.append(
            f"<p style='background:#fdd;padding:.5em'><b>partial: "
            f"{status['walkers_done']} of {status['n_walkers']} walkers</b> (the sweep "
            "has not finished; every estimate below is over the walkers done)</p>"
        )
    cal = [m for m in sorted(df.model.unique()) if is_calibrated(m)]
    if cal:
        banner.append(
            f"<p style='background:#ffe9b3;padding:.5em'>⚠ <b>{e(', '.join(cal))}</b>: "
            "calibrated by CMA-ES to the paper's own push results, so its thresholds "
            "are fits, not evidence for the paper.</p>"
        )
    keys = (
        "flexwalk_version",
        "git_commit",
        "run_started_utc",
        "config_path",
        "config_sha256",
        "dt_s",
        "horizon_s",
        "taichi_version",
        "numpy_version",
        "pandas_version",
        "pyarrow_version",
        "python_version",
        "warmup",
    )
    prov_short = _rounded({k: prov.get(k) for k in keys if k in prov})
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>flexwalk report: {e(name)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;"
        "font-size:14px}img{max-width:100%}pre{background:#f4f4f4;padding:1em;overflow:auto;"
        "font-size:12px}</style></head><body>",
        f"<h1>flexwalk report: {e(name)}</h1>",
        *banner,
        f"<p>{len(df)} walkers; model reading <b>{e(', '.join(sorted(df.model.unique())))}</b>. "
        "A push is 'survived' when the walker is still walking at the end of the run. "
        "Angles are multiples of π rad, forces in N, times in s.</p>",
        "<h2>Paper against flexwalk</h2>",
        "<p>f50 is the force that half the onset phases survive, from a logistic fit over all "
        f"{df.onset_phase.nunique()} onset phases, with its 95 % profile-likelihood interval "
        "('sharp': no overlap of walks and falls, the interval is the grid gap). The strict "
        "threshold is the largest force such that every weaker push survived at every phase "
        f"(forces tested: {df.force_N.nunique()} values, {_grid_text(df.force_N)}).</p>",
        table.to_html(index=False, escape=True),
        "<h2>Outcomes</h2>",
        counts.to_frame("walkers").to_html(escape=True),
        extra,
    ]
    parts.append(
        "<p>Maps and curves aggregate over the axes they do not show as the "
        "<b>fraction of walkers walking</b> (over the onset phases, and over any other "
        "axis named in the caption); sweeps over several model readings, windows or "
        "swept parameters are drawn one facet per value, never pooled.</p>"
    )
    for f, cap in figs:
        svg = Path(f).with_suffix(".svg").name
        link = f" (<a href='{e(svg)}'>SVG</a>)" if svg in svgs else ""
        parts.append(f"<h2>{e(cap)}</h2><img src='{e(f)}' alt='{e(cap)}'>{link}")
    parts += [
        "<h2>f50 per condition</h2><p>Every estimate, with f90, f10, the isotonic "
        "cross-check and the strict threshold, is in <a href='thresholds.csv'>thresholds.csv</a>; "
        "the survival curves in <a href='survival_curves.csv'>survival_curves.csv</a>.</p>",
        th.to_html(escape=True) if not th.empty else "",
        boundary,
        "<h2>Provenance</h2>",
        f"<pre>{e(json.dumps(prov_short, indent=1))}</pre>",
        "<details><summary>config</summary>",
        f"<pre>{e(prov.get('config_text', ''))}</pre></details>",
        "<details><summary>model reading</summary>",
        f"<pre>{e(json.dumps(prov.get('models', {}), indent=1))}</pre></details>",
        "</body></html>",
    ]
    return "\n".join(parts)
