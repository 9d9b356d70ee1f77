"""The report stage: robustness heatmaps, threshold tables and the paper's Fig. 3, as HTML.

`write_report` reads only the Parquet dataset (and, for Fig. 3, runs single walkers of the
dataset's model reading). Each figure is drawn only when the dataset's axes support it.
The HTML references its PNG/SVG files by relative path and needs no network.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np
import pandas as pd

from kernels.params import PI

from . import store
from .classify import OUTCOMES

# Okabe-Ito, colour-blind safe
COLORS = {
    "walking": "#009E73",
    "fell_forward": "#D55E00",
    "fell_backward": "#0072B2",
    "stopped": "#E69F00",
    "diverged": "#000000",
}
PAPER = [  # (label, direction, phi_m/pi, largest survived force N, note)
    ("forward, unmodulated", +1, 0.05, 20.0, "falls above about 20 N"),
    ("forward, φ_m = 0", +1, 0.00, 150.0, "survives up to about 150 N"),
    ("backward, φ_m = 0.08π", -1, 0.08, 150.0, "'similar results' (Fig. 3c: 150 N)"),
]


def largest_survived(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Largest |force| (N) per group and push direction such that every weaker push of that
    direction in the group, from 0 N up, was survived (outcome 'walking').

    Returns columns `by` + direction (+1 forward, -1 backward), largest_survived_N,
    censored (True when even the largest force tested was survived), upper_edge_N (the
    largest |force| survived at all) and isolated_falls (forces below the upper edge that
    fell: near-threshold falls that a last-bit change can add or remove).
    """
    rows = []
    for key, g in df.groupby(by, observed=True, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        for sign in (+1, -1):
            h = g[(np.sign(g.force_N) == sign) | (g.force_N == 0)]
            if (h.force_N != 0).sum() == 0:
                continue
            h = h.assign(f=h.force_N.abs()).sort_values("f")
            ok = (h.groupby("f").outcome.agg(lambda s: (s == "walking").all())).sort_index()
            fs = ok.index.to_numpy()
            bad = np.flatnonzero(~ok.to_numpy())
            if len(bad) == 0:
                best, censored = fs[-1], True
            elif bad[0] == 0:
                best, censored = 0.0, False
            else:
                best, censored = fs[bad[0] - 1], False
            okv = ok.to_numpy()
            upper = float(fs[okv].max()) if okv.any() else 0.0
            holes = int((~okv[fs < upper]).sum())
            rows.append({**dict(zip(by, key, strict=True)), "direction": sign,
                         "largest_survived_N": float(best), "censored": bool(censored),
                         "upper_edge_N": upper, "isolated_falls": holes})  # fmt: skip
    return pd.DataFrame(rows)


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


def fig_outcome_maps(df: pd.DataFrame, out: Path) -> list[tuple[str, str]]:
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
        name = f"outcome_force_phim_dur{dur:g}"
        figs.append(
            (_save(fig, out, name, svg=True)[0], f"Outcome over force × φ_m, {dur:g} s push")
        )
    return figs


def fig_margin(df: pd.DataFrame, out: Path, th: pd.DataFrame) -> list[tuple[str, str]]:
    """Largest survived force against phi_m, band over onset phases, paper points."""
    if df.phi_m_rad.nunique() < 2 or th.empty:
        return []
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    dur = 0.5 if (df.push_duration_s == 0.5).any() else np.sort(df.push_duration_s.unique())[0]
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
    for label, sign, phim, f, _ in PAPER:
        ax.plot([phim], [f], marker="*", ms=13, ls="none",
                color=COLORS["fell_forward"] if sign > 0 else COLORS["fell_backward"],
                markeredgecolor="k")  # fmt: skip
        ax.annotate(f"Ohgane et al. 2005: {label}", (phim, f), fontsize=7, xytext=(4, 4),
                    textcoords="offset points")  # fmt: skip
    ax.set_xlabel("φ_m (π rad)")
    ax.set_ylabel("largest survived force (N)")
    ax.set_title(f"Robustness margin, {dur:g} s push (band: spread over onset phases)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return [(_save(fig, out, "margin", svg=True)[0], "Robustness margin against φ_m")]


def fig_phase(df: pd.DataFrame, out: Path, best_phim: float | None) -> list[tuple[str, str]]:
    if df.onset_phase.nunique() < 2 or df.force_N.nunique() < 2:
        return []
    plt = _plt()
    normal = 0.05 * PI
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
    return [(_save(fig, out, "force_phase")[0], "Where in the gait cycle a push is most dangerous")]


def fig_duration(df: pd.DataFrame, out: Path) -> list[tuple[str, str]]:
    if df.push_duration_s.nunique() < 2 or df.force_N.nunique() < 2:
        return []
    plt = _plt()
    normal = 0.05 * PI
    g = df[np.isclose(df.phi_m_rad, normal)] if np.isclose(df.phi_m_rad, normal).any() else df
    fig, ax = plt.subplots(figsize=(6, 3.6))
    _heat(ax, g, "force_N", "push_duration_s")
    ax.set_xlabel("push force (N)")
    ax.set_ylabel("push duration (s)")
    ax.set_title("Force × duration (impulse view), unmodulated", fontsize=9)
    _legend(fig)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return [(_save(fig, out, "force_duration")[0], "Force × push duration")]


def fig_fall_time(df: pd.DataFrame, out: Path) -> list[tuple[str, str]]:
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
    return [(_save(fig, out, "fall_time")[0], "Fall time after push onset")]


def rescue_forces(th: pd.DataFrame) -> tuple[float, float]:
    """Forces (N) for Fig. 3: the paper's 150 N, or where this dataset's modulated walkers
    survive: the largest survived force at phi_m = 0 forward, 0.08 pi backward, for the
    first onset phase (Fig. 3 pushes at phase 0) and the 0.5 s push."""
    out = []
    for sign, phim in ((+1, 0.0), (-1, 0.08 * PI)):
        t = th[(th.direction == sign) & np.isclose(th.phi_m_rad, phim)]
        if "push_duration_s" in t and (t.push_duration_s == 0.5).any():
            t = t[t.push_duration_s == 0.5]
        if "onset_phase" in t and len(t):
            t = t[t.onset_phase == t.onset_phase.min()]
        f = float(t.largest_survived_N.min()) if len(t) else 150.0
        out.append(sign * (min(150.0, f) if f > 0 else 150.0))
    return out[0], out[1]


def fig_paper3(
    out: Path, model: str, backend, dt: float, forces=(150.0, -150.0)
) -> list[tuple[str, str]]:
    """Fig. 3a-d: unmodulated and modulated walkers under the same push."""
    from kernels.params import load_reading

    from .simulate import Push, draw_knee, draw_sticks, resolve_onset, simulate_one

    plt = _plt()
    r = load_reading(model)
    onset = resolve_onset(r, Push(onset_phase=0.0), backend, dt)  # one warm-up for all four
    figs = []
    for tag, force, phim in (("a_b", forces[0], 0.0), ("c_d", forces[1], 0.08 * PI)):
        fig, axes = plt.subplots(3, 1, figsize=(11, 8.5), gridspec_kw={"height_ratios": [1, 1, 1]})
        for ax, pm, lab in ((axes[0], r.params.phi_normal, "φ_c = 0.05π throughout"),
                            (axes[1], phim, f"φ_m = {_pi(phim)} for 2 s")):  # fmt: skip
            push = Push(force_N=force, onset_s=onset, duration_s=0.5, phi_m_rad=pm, window_s=2.0)
            summ, tr = simulate_one(r, backend, t_end=16.0, dt=dt, push=push, transient_s=2.0)
            on = summ["push"]["onset_s"]
            seg = tr[(tr.t_s >= on - 1.0) & (tr.t_s <= on + 4.0)]
            draw_sticks(ax, seg, summ, every_s=0.08)
            ax.set_title(f"{force:+.0f} N for 0.5 s, {lab}: {summ['outcome']}", fontsize=9)
            if pm != r.params.phi_normal:
                draw_knee(axes[2], tr[(tr.t_s >= on - 2.0) & (tr.t_s <= on + 5.0)], summ)
        axes[2].set_title(
            "knee angle of leg A, modulated walker (● at BSP, dotted φ_c)", fontsize=9
        )
        fig.tight_layout()
        figs.append((_save(fig, out, f"fig3{tag}")[0],
                     f"Fig. 3{tag.replace('_', '–')}: {force:+.0f} N push, unmodulated vs φ_m = {_pi(phim)}"))  # fmt: skip
    return figs


def summary_table(th: pd.DataFrame) -> pd.DataFrame:
    """Largest survived force, paper against flexwalk, for the paper's conditions."""
    rows = []
    dur = (
        0.5
        if (th.push_duration_s == 0.5).any()
        else (th.push_duration_s.min() if len(th) else None)
    )
    for label, sign, phim, f, note in PAPER:
        t = th[
            (th.direction == sign)
            & np.isclose(th.phi_m_rad, phim * PI)
            & (th.push_duration_s == dur)
        ]
        if t.empty:
            ours = "not in this sweep"
        else:
            v = t.largest_survived_N
            cens = "≥" if t.censored.any() else ""
            ours = f"{cens}{v.median():g} N (onsets: {v.min():g}–{v.max():g} N)"
            if t.isolated_falls.sum():
                ours += (f"; largest survived at all {t.upper_edge_N.median():g} N, with "
                         f"{int(t.isolated_falls.sum())} fall(s) at weaker pushes")  # fmt: skip
        rows.append({"condition": label, "paper": f"{f:g} N ({note})", "flexwalk": ours})
    return pd.DataFrame(rows)


def write_report(
    results: str | Path, out: str | Path | None = None, backend=None, dt: float | None = None
) -> Path:
    """Write index.html and its figures for the dataset in `results`. Returns the HTML path."""
    df = store.read_dataset(results)
    prov = store.provenance(results)
    name = Path(results).name
    out = Path(out or Path("reports") / name)
    out.mkdir(parents=True, exist_ok=True)
    df["outcome"] = df.outcome.astype(str)
    th = largest_survived(df, ["phi_m_rad", "onset_phase", "push_duration_s"])
    best_phim = None
    if not th.empty and (th.direction == 1).any():
        fw = th[th.direction == 1].groupby("phi_m_rad").largest_survived_N.median()
        best_phim = float(fw.idxmax())
    figs = []
    figs += fig_outcome_maps(df, out)
    figs += fig_margin(df, out, th)
    figs += fig_phase(df, out, best_phim)
    figs += fig_duration(df, out)
    figs += fig_fall_time(df, out)
    if backend is not None:
        model = df.model.iloc[0]
        dt = dt or float(prov.get("dt_s", 5e-4))
        figs += fig_paper3(out, model, backend, dt, rescue_forces(th))
    table = summary_table(th)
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
