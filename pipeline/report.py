"""The report stage: robustness heatmaps, threshold tables and the paper's Fig. 3, as HTML.

`write_report` only reads: the Parquet dataset, its provenance, and the Fig. 3 walkers the
sweep traced (``_fig3.parquet``). Thresholds are taken per condition (every swept axis but
the force, `analysis.thresholds.condition_columns`), and the figures are drawn once per
combination of the swept facet axes (model reading, window, ``params.*``): nothing is
pooled. Each figure is drawn only when the dataset's axes support it. The HTML references
its PNG/SVG files by relative path and needs no network.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np
import pandas as pd

from kernels.params import PI

from . import store
from .analysis.thresholds import PAPER, condition_columns, largest_survived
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
    ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap, vmin=-0.5, vmax=len(OUTCOMES) - 0.5,
              interpolation="nearest")  # fmt: skip
    _ticks(ax.set_xticks, ax.set_xticklabels, xs, xfmt)
    _ticks(ax.set_yticks, ax.set_yticklabels, ys, yfmt)


def _ticks(set_ticks, set_labels, vals, fmt, max_ticks=9):
    step = max(1, int(np.ceil(len(vals) / max_ticks)))
    idx = np.arange(0, len(vals), step)
    set_ticks(idx)
    set_labels([fmt(vals[i]) if fmt else f"{vals[i]:g}" for i in idx], fontsize=7)


def _legend(fig):
    from matplotlib.patches import Patch

    fig.legend(handles=[Patch(color=COLORS[o], label=o.replace("_", " ")) for o in OUTCOMES],
               loc="lower center", ncol=5, fontsize=8, frameon=False)  # fmt: skip


def _save(fig, out: Path, name: str, svg: bool = False) -> list[str]:
    files = [f"{name}.png"]
    fig.savefig(out / files[0], dpi=110)
    if svg:
        files.append(f"{name}.svg")
        fig.savefig(out / files[1], metadata={"Date": None})
    _plt().close(fig)
    return files


def fig_outcome_maps(
    df: pd.DataFrame, out: Path, tag: str = "", title: str = ""
) -> list[tuple[str, str]]:
    """Force x phi_m, small multiples per onset phase, one figure per push duration."""
    if df.force_N.nunique() < 2 or df.phi_m_rad.nunique() < 2:
        return []
    plt = _plt()
    figs = []
    phases = np.sort(df.onset_phase.unique())
    for dur in np.sort(df.push_duration_s.unique()):
        g0 = df[df.push_duration_s == dur]
        fig, axes = plt.subplots(
            1, len(phases), figsize=(3.2 * len(phases) + 1, 3.6), squeeze=False
        )
        for ax, ph in zip(axes[0], phases, strict=True):
            _heat(ax, g0[g0.onset_phase == ph], "force_N", "phi_m_rad", yfmt=_pi)
            ax.set_title(f"onset phase {ph:g}", fontsize=9)
            ax.set_xlabel("push force (N)")
        axes[0][0].set_ylabel("φ_m (π rad)")
        fig.suptitle(f"Outcome, {dur:g} s push", fontsize=10)
        _legend(fig)
        fig.tight_layout(rect=(0, 0.08, 1, 1))
        name = f"outcome_force_phim_dur{dur:g}{tag}"
        figs.append(
            (_save(fig, out, name, svg=True)[0], f"Outcome over force × φ_m, {dur:g} s push{title}")
        )
    return figs


def fig_margin(
    df: pd.DataFrame, out: Path, th: pd.DataFrame, tag: str = "", title: str = ""
) -> list[tuple[str, str]]:
    """Largest survived force against phi_m, band over onset phases, paper points."""
    if df.phi_m_rad.nunique() < 2 or th.empty:
        return []
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    d0 = DEFAULTS["push_duration_s"]
    dur = d0 if (df.push_duration_s == d0).any() else np.sort(df.push_duration_s.unique())[0]
    t = th[th.push_duration_s == dur]
    for sign, col, lab in (
        (+1, COLORS["fell_forward"], "forward"),
        (-1, COLORS["fell_backward"], "backward"),
    ):
        g = t[t.direction == sign].groupby("phi_m_rad").largest_survived_N
        if g.ngroups == 0:
            continue
        x = np.array(list(g.groups)) / PI
        ax.plot(
            x, g.median().to_numpy(), "-o", color=col, ms=3, label=f"{lab} (median over onsets)"
        )
        ax.fill_between(x, g.min().to_numpy(), g.max().to_numpy(), color=col, alpha=0.2)
    for lab_, sign, phim, f, _ in PAPER:
        ax.plot([phim], [f], marker="*", ms=13, ls="none",
                color=COLORS["fell_forward"] if sign > 0 else COLORS["fell_backward"],
                markeredgecolor="k")  # fmt: skip
        ax.annotate(f"Ohgane et al. 2005: {lab_}", (phim, f), fontsize=7, xytext=(4, 4),
                    textcoords="offset points")  # fmt: skip
    ax.set_xlabel("φ_m (π rad)")
    ax.set_ylabel("largest survived force (N)")
    ax.set_title(f"Robustness margin, {dur:g} s push (band: spread over onset phases)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return [(_save(fig, out, f"margin{tag}", svg=True)[0], f"Robustness margin against φ_m{title}")]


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
    return [(_save(fig, out, f"force_phase{tag}")[0],
             f"Where in the gait cycle a push is most dangerous{title}")]  # fmt: skip


def fig_duration(
    df: pd.DataFrame, out: Path, tag: str = "", title: str = ""
) -> list[tuple[str, str]]:
    if df.push_duration_s.nunique() < 2 or df.force_N.nunique() < 2:
        return []
    plt = _plt()
    normal = phi_normal_default()
    g = df[np.isclose(df.phi_m_rad, normal)] if np.isclose(df.phi_m_rad, normal).any() else df
    fig, ax = plt.subplots(figsize=(6, 3.6))
    _heat(ax, g, "force_N", "push_duration_s")
    ax.set_xlabel("push force (N)")
    ax.set_ylabel("push duration (s)")
    ax.set_title("Force × duration (impulse view), unmodulated", fontsize=9)
    _legend(fig)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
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
    lengths = tuple(p.get(k, d) for k, d in (("l1", 0.4), ("l2", 0.5), ("l3", 0.4), ("l4", 0.5)))
    mine = traces[traces.model == model]
    tag_model = "" if traces.model.nunique() == 1 else f"_{_slug(model)}"
    figs = []
    for tag, _, phim in PANELS:
        panel = mine[mine.panel == tag]
        if panel.empty:
            continue
        force = float(panel.force_N.iloc[0])
        fig, axes = plt.subplots(3, 1, figsize=(11, 8.5), gridspec_kw={"height_ratios": [1, 1, 1]})
        for ax, modulated in ((axes[0], False), (axes[1], True)):
            tr = panel[panel.modulated == modulated]
            summ = walker_summary(tr)
            on, pm = summ["push"]["onset_s"], summ["push"]["phi_m_rad"]
            lab = (f"φ_m = {_pi(pm)} for {summ['push']['window_s']:g} s" if modulated
                   else f"φ_c = {_pi(summ['phi_normal_rad'])} throughout")  # fmt: skip
            seg = tr[(tr.t_s >= on - 1.0) & (tr.t_s <= on + 4.0)]
            draw_sticks(ax, seg, summ, every_s=0.08, lengths=lengths)
            dur = summ["push"]["duration_s"]
            ax.set_title(f"{force:+.0f} N for {dur:g} s, {lab}: {summ['outcome']}", fontsize=9)
            if modulated:
                draw_knee(axes[2], tr[(tr.t_s >= on - 2.0) & (tr.t_s <= on + 5.0)], summ)
        axes[2].set_title(
            "knee angle of leg A, modulated walker (● at BSP, dotted φ_c)", fontsize=9
        )
        fig.tight_layout()
        figs.append((_save(fig, out, f"fig3{tag}{tag_model}")[0],
                     f"Fig. 3{tag.replace('_', '–')} ({model}): {force:+.0f} N push, unmodulated vs φ_m = {_pi(phim)}"))  # fmt: skip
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
    return [(dict(zip(facets, k if isinstance(k, tuple) else (k,), strict=True)), g)
            for k, g in df.groupby(facets, observed=True, sort=True)]  # fmt: skip


def summary_table(th: pd.DataFrame, facets: list[str] | None = None) -> pd.DataFrame:
    """Largest survived force, paper against flexwalk, for the paper's conditions; one row
    per condition and combination of the facet axes."""
    rows = []
    d0 = DEFAULTS["push_duration_s"]
    dur = (
        d0 if (th.push_duration_s == d0).any() else (th.push_duration_s.min() if len(th) else None)
    )
    for key, tg in _facet_groups(th, facets or []):
        for label_, sign, phim, f, note in PAPER:
            t = tg[(tg.direction == sign) & np.isclose(tg.phi_m_rad, phim * PI)
                   & (tg.push_duration_s == dur)]  # fmt: skip
            if t.empty:
                ours = "not in this sweep"
            else:
                v = t.largest_survived_N
                cens = "≥" if t.censored.any() else ""
                ours = f"{cens}{v.median():g} N (onsets: {v.min():g}–{v.max():g} N)"
                if t.isolated_falls.sum():
                    ours += (f"; largest survived at all {t.upper_edge_N.median():g} N, with "
                             f"{int(t.isolated_falls.sum())} fall(s) at weaker pushes")  # fmt: skip
            rows.append({**{label(c): v for c, v in key.items()}, "condition": label_,
                         "paper": f"{f:g} N ({note})", "flexwalk": ours})  # fmt: skip
    return pd.DataFrame(rows)


def write_report(results: str | Path, out: str | Path | None = None) -> Path:
    """Write index.html and its figures for the dataset in `results`; only reads the dataset
    (and the Fig. 3 walkers the sweep recorded). Returns the HTML path."""
    df = store.read_dataset(results)
    prov = store.provenance(results)
    name = Path(results).name
    out = Path(out or Path("reports") / name)
    out.mkdir(parents=True, exist_ok=True)
    df["outcome"] = df.outcome.astype(str)
    facets = facet_columns(df)
    by = facets + [c for c in ("push_duration_s", "phi_m_rad", "onset_phase")
                   if c in condition_columns(df)]  # fmt: skip
    by += [c for c in condition_columns(df) if c not in by and df[c].nunique() > 1]
    th = largest_survived(df, by)
    figs = []
    for key, g in _facet_groups(df, facets):
        tag = "".join(
            f"_{_slug(c.replace(PARAM_PREFIX, ''))}-{_slug(_val(v))}" for c, v in key.items()
        )
        title = "".join(f", {label(c)} = {_val(v)}" for c, v in key.items())
        tg = th
        for c, v in key.items():
            tg = tg[tg[c] == v]
        best_phim = None
        if not tg.empty and (tg.direction == 1).any():
            fw = tg[tg.direction == 1].groupby("phi_m_rad").largest_survived_N.median()
            best_phim = float(fw.idxmax())
        figs += fig_outcome_maps(g, out, tag, title)
        figs += fig_margin(g, out, tg, tag, title)
        figs += fig_phase(g, out, best_phim, tag, title)
        figs += fig_duration(g, out, tag, title)
        figs += fig_fall_time(g, out, tag, title)
    traces = store.read_fig3(results)
    if traces is not None:
        for model in sorted(traces.model.unique()):
            figs += fig_paper3(out, traces, model, prov)
    table = summary_table(th, facets)
    counts = df.outcome.value_counts().reindex(list(OUTCOMES), fill_value=0)
    th.to_csv(out / "thresholds.csv", index=False)
    page = _html(name, df, prov, table, counts, figs, th)
    path = out / "index.html"
    path.write_text(page)
    return path


def _html(name, df, prov, table, counts, figs, th) -> str:
    e = html.escape
    prov_short = {k: prov.get(k) for k in ("flexwalk_version", "config_path", "config_sha256",
                                            "dt_s", "horizon_s", "taichi_version", "numpy_version",
                                            "python_version", "warmup")}  # fmt: skip
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>flexwalk report: {e(name)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;"
        "font-size:14px}img{max-width:100%}pre{background:#f4f4f4;padding:1em;overflow:auto;"
        "font-size:12px}</style></head><body>",
        f"<h1>flexwalk report: {e(name)}</h1>",
        f"<p>{len(df)} walkers; model reading <b>{e(', '.join(sorted(df.model.unique())))}</b>. "
        "A push is 'survived' when the walker is still walking at the end of the run. "
        "Angles are multiples of π rad, forces in N, times in s.</p>",
        "<h2>Largest survived force: paper against flexwalk</h2>",
        table.to_html(index=False, escape=True),
        "<h2>Outcomes</h2>",
        counts.to_frame("walkers").to_html(escape=True),
    ]
    for f, cap in figs:
        parts.append(f"<h2>{e(cap)}</h2><img src='{e(f)}' alt='{e(cap)}'>")
    parts += [
        "<h2>Thresholds per condition</h2><p>Also in <a href='thresholds.csv'>thresholds.csv</a>.</p>",
        th.assign(phi_m_over_pi=th.phi_m_rad / PI).drop(columns="phi_m_rad").to_html(index=False)
        if not th.empty
        else "",
        "<h2>Provenance</h2>",
        f"<pre>{e(json.dumps(prov_short, indent=1))}</pre>",
        "<details><summary>config</summary>",
        f"<pre>{e(prov.get('config_text', ''))}</pre></details>",
        "<details><summary>model reading</summary>",
        f"<pre>{e(json.dumps(prov.get('models', {}), indent=1))}</pre></details>",
        "</body></html>",
    ]
    return "\n".join(parts)
