"""`write_report`: read a dataset, draw its figures, write one HTML page with a contents list
and one section per question (`style.SECTIONS`); a section without data is left out."""

from __future__ import annotations

import html
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from kernels.params import PI, is_calibrated
from pipeline.analysis.perturbations import best_modulation, kind_of, present_kinds, size_estimates
from pipeline.analysis.survival import curves
from pipeline.analysis.thresholds import (
    boundary_walkers,
    condition_columns,
    thresholds_table,
)
from pipeline.axes import PARAM_PREFIX, label, phi_normal_default
from pipeline.stages import store
from pipeline.stages.report import folder, friction, maps, prc, push, rough, strategies
from pipeline.stages.report import kinds as kfig
from pipeline.stages.report.paper import fig_boundary, fig_gate, fig_paper3
from pipeline.stages.report.style import SECTIONS, Figure, slug, val_text
from pipeline.stages.report.tables import (
    boundary_html,
    facet_columns,
    facet_groups,
    grid_text,
    outcomes_html,
    pivot_html,
    replay_command,
    rounded,
    summary_table,
    table_html,
    threshold_pivot,
)

RESET_STRATEGY = strategies.RESET  # a dataset that compares strategies has it varied


def default_report_dir(results: str | Path) -> Path:
    """reports/<dataset directory name>, beside the results (never inside them)."""
    return Path("reports") / Path(results).resolve().name


def _source(prov: dict, df: pd.DataFrame) -> str:
    """'config X, model Y': where every figure of the page came from."""
    models = ", ".join(sorted(df.model.unique()))
    cfg = prov.get("config_path") or "not recorded"
    return f"Config {cfg}, model {models}"


def _controllers(prov: dict, df: pd.DataFrame) -> str:
    """Which posture controller each model reading of the page has: the seed's neural gate
    g(g(u13) - g(u14)) of neurons 13-16, or a kinematic latch (docs/MODEL.md, D2)."""
    out = []
    for m in sorted(df.model.unique()):
        gate = prov.get("models", {}).get(m, {}).get("variant", {}).get("gate")
        if gate in ("literal", "swap"):
            out.append(f"{m}: the posture gate is neural (neurons 13–16, the seed's Eq. 2)")
        elif gate is not None:
            out.append(f"{m}: the posture gate is a kinematic latch ('{gate}'), not neural")
    return "; ".join(out)


def _check_out(results, out: Path) -> None:
    if store.is_inside(out, results):
        raise store.StoreError(f"{out}: inside the dataset {results}; write the report elsewhere")
    held = store.dataset_holding(out)
    if held is not None:
        raise store.StoreError(
            f"{out}: inside another flexwalk dataset ({held}); a report there would break "
            "that dataset's readers; write the report elsewhere"
        )


def write_report(
    results: str | Path,
    out: str | Path | None = None,
    *,
    allow_partial: bool = False,
    quiet: bool = True,
    overwrite: bool = False,
) -> Path:
    """Write index.html and its figures for the dataset in `results`; only reads the dataset
    (and the Fig. 3 walkers the sweep recorded). An unfinished dataset is refused unless
    `allow_partial`, and then the page says "partial: k of n walkers". The report owns its
    folder (`report.folder`): written whole and renamed into place, it replaces this
    dataset's older report, and another dataset's only with `overwrite`. Returns the HTML
    path."""
    final = Path(out or default_report_dir(results))
    _check_out(results, final)
    status = store.require_dataset(results, allow_partial=allow_partial)
    folder.check_target(final.absolute(), Path(results), overwrite)  # before any work
    df = store.read_dataset(results)
    if not quiet:
        print(f"report: {len(df)} walkers -> {final}", file=sys.stderr)
    with folder.writing(final, Path(results), overwrite) as out:
        _write_page(results, out, df, status)
    return final / "index.html"


def _write_page(results, out: Path, df: pd.DataFrame, status: dict) -> None:
    """The page, its figures and tables, into the folder `out`."""
    prov = store.provenance(results)
    name = prov.get("sweep_name") or Path(results).name
    df["outcome"] = df.outcome.astype(str)
    full = df
    src = _source(prov, df)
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
    figs = _push_figures(df, th, cv, facets, out, src)
    figs += _traced_figures(results, out, prov, src)
    blocks: dict[str, str] = {}
    blocks["friction"], ffigs = friction.write_friction(th, out, src)
    figs += ffigs
    th_out = th.assign(
        perturbation="push",
        size_unit="N",
        size_50=th.get("f50_N"),
        size_50_ci_low=th.get("f50_ci_low_N"),
        size_50_ci_high=th.get("f50_ci_high_N"),
    )
    if other:
        rest, kfigs = _kind_sections(full, other, out, src, blocks)
        th_out = pd.concat([th_out, rest], ignore_index=True)
        figs += kfigs
    figs += _strategy_figures(full, out, src)
    bw = boundary_walkers(df, th, by)
    if not bw.empty:
        bw = bw.assign(replay=[replay_command(results, i) for i in bw.walker_id])
        bw.to_csv(out / "boundary_walkers.csv", index=False)
        blocks["boundary"] = boundary_html(bw)
    th_out.to_csv(out / "thresholds.csv", index=False)
    cv.to_csv(out / "survival_curves.csv", index=False)
    blocks["paper"] = _paper_block(df, th, facets)
    blocks["outcomes"] = _outcomes_block(full, th, facets)
    blocks["provenance"] = _provenance_block(prov)
    gates = _controllers(prov, full)
    page = _page(name, full, status, figs, blocks, f"{src}. {gates}" if gates else src)
    (out / "index.html").write_text(page)


def _traced_figures(results, out: Path, prov: dict, src: str) -> list[Figure]:
    """The figures of the walkers the sweep traced: Fig. 3 and the gate per reading, and
    the boundary walkers' strips."""
    figs: list[Figure] = []
    traces = store.read_fig3(results)
    if traces is not None:
        for model in sorted(traces.model.unique()):
            figs += fig_paper3(out, traces, model, prov, src)
            figs += fig_gate(out, traces, model, prov, src)
    strips = store.read_boundary(results)
    if strips is not None and not strips.empty:
        figs += fig_boundary(out, strips, prov, src)
    return figs


def _kind_sections(full, other, out: Path, src: str, blocks: dict) -> tuple[pd.DataFrame, list]:
    """The perturbation kinds other than the push: their s50 rows (for thresholds.csv),
    figures, perturbations.csv and, for rough ground, the mean first-passage times; their
    HTML blocks go into `blocks`."""
    est = size_estimates(full)
    best = best_modulation(est, phi_normal_default())
    figs = kfig.fig_kinds(est, out, src) + kfig.fig_kind_maps(full, out, src)
    rest = est[est.perturbation != "push"].rename(
        columns={
            "s50": "size_50",
            "s50_ci_low": "size_50_ci_low",
            "s50_ci_high": "size_50_ci_high",
            "s50_ci_level": "ci_level",
        }
    )
    best.to_csv(out / "perturbations.csv", index=False)
    blocks["kinds"] = kfig.kinds_html(best)
    if any(k.column == rough.SIGMA for k in other):
        mfpt, rfigs = rough.write_mfpt(full, out, src)
        figs += rfigs
        blocks["rough"] = rough.mfpt_html(mfpt)
    return rest, figs


def _strategy_figures(full, out: Path, src: str) -> list[Figure]:
    """The strategies' table and figures (where a strategy axis varies), the phase response
    curves, and the policies' curves (where the phi_c policy varies)."""
    figs: list[Figure] = []
    if RESET_STRATEGY in full and full[RESET_STRATEGY].nunique() > 1:
        st = strategies.strategies_table(full)
        st.to_csv(out / "strategies.csv", index=False)
        figs += strategies.fig_strategies(st, out, src)
    ptab, pfigs = prc.fig_prc(full, out, src)
    figs += pfigs
    if "phi_c_policy" in full and full.phi_c_policy.nunique() > 1:
        pol, pfigs = kfig.fig_policy_curves(full, out, src)
        pol.to_csv(out / "policy_curves.csv", index=False)
        figs += pfigs
    return figs


def _push_figures(df, th, cv, facets, out: Path, src: str) -> list[Figure]:
    """The push figures, one set per facet (model reading, window, params.*)."""
    figs: list[Figure] = []
    if th.empty:  # a sweep of other kinds only has no pushes
        return figs
    for key, g in facet_groups(df, facets):
        tag = "".join(
            f"_{slug(c.replace(PARAM_PREFIX, ''))}-{slug(val_text(v))}" for c, v in key.items()
        )
        title = "".join(f", {label(c)} = {val_text(v)}" for c, v in key.items())
        tg, cg = th, cv
        for c, v in key.items():
            tg, cg = tg[tg[c] == v], cg[cg[c] == v]
        best_phim = None
        if not tg.empty and (tg.direction == "forward").any():
            fw = tg[tg.direction == "forward"].groupby("phi_m_rad").f50_N.max()
            best_phim = float(fw.idxmax()) if fw.notna().any() else None
        fc = push.Facet(out, tag, title, src)
        figs += push.fig_survival(cg, tg, fc)
        figs += push.fig_f50(tg, fc)
        figs += maps.fig_robustness_maps(g, fc)
        figs += push.fig_pwalk_maps(g, fc)
        figs += push.fig_phase(g, best_phim, fc)
        figs += push.fig_duration(g, fc)
        figs += push.fig_fall_time(g, fc)
    return figs


def _paper_block(df: pd.DataFrame, th: pd.DataFrame, facets: list[str]) -> str:
    table = summary_table(th, facets)
    if th.empty:
        return ""
    t = _rescue_text(th)
    rescue = f"<p>{html.escape(t)}</p>" if t else ""
    return (
        "<p>The seed's push results, quoted as the seed states them, against this sweep. "
        "f50 is the force that half the onset phases survive, from a logistic fit over all "
        f"{df.onset_phase.nunique()} onset phases. Its interval takes the onset phase as "
        "the sampling unit (a fragile phase stays fragile at every force): the order "
        "statistics of the per-phase thresholds' brackets around their median, interpolated "
        "to 95 % from 6 phases on (below, the order-statistic interval at its exact "
        "coverage, written after 'at'); thresholds.csv keeps the uninterpolated one as "
        "f50_order_ci_* and the profile-likelihood interval, which treats every walker as "
        "independent, as f50_profile_ci_*. 'sharp': walks and falls do not overlap; 'non-monotone': "
        "P(walk | F) crosses 0.5 more than once, and the f50 is not the answer. The strict "
        "threshold is the largest force such that every weaker push survived at every phase "
        f"(forces tested: {df.force_N.nunique()} values, {grid_text(df.force_N)}). 'Sign "
        "reproduced' asks whether this walker shows the claim's direction beyond the intervals: "
        "that the whole f50 interval of the unmodulated walker lies below the named push, or "
        "that the modulated interval lies above the unmodulated one ('direction only' where "
        "the f50 rises but the intervals meet; a non-monotone condition has no threshold to "
        "compare). The seed's own text is not consistent: it says 'weaker than 150 N' while "
        "its Fig. 3 overcomes a 150 N push; its backward thresholds are read from Fig. 3c, "
        "not stated. The size "
        "ratio is flexwalk's f50 over the force the seed gives as a threshold.</p>"
        + table_html(table)
        + rescue
    )


def _rescue_text(th: pd.DataFrame) -> str:
    """The forward rescue as a factor, flexwalk against the seed's 150 / 20 N."""
    dur = push.default_duration(th)
    t = th[(th.direction == "forward") & (th.push_duration_s == dur)]
    if "model" in t and t.model.nunique() > 1:
        return ""
    base = t[np.isclose(t.phi_m_rad, 0.05 * PI)]
    mod = t[np.isclose(t.phi_m_rad, 0.0)]
    if len(base) != 1 or len(mod) != 1:
        return ""
    b, m = base.f50_N.iloc[0], mod.f50_N.iloc[0]
    if not (np.isfinite(b) and np.isfinite(m) and b > 0):
        return ""
    return (
        f"Forward rescue by φ_m = 0: f50 × {m / b:.1f} here ({b:.1f} → {m:.1f} N); the seed's "
        "20 → 150 N is × 7.5."
    )


def _outcomes_block(full: pd.DataFrame, th: pd.DataFrame, facets: list[str]) -> str:
    return (
        outcomes_html(full)
        + "<p>Every estimate, with f90, f10, the isotonic cross-check and the strict "
        "threshold, is in <a href='thresholds.csv'>thresholds.csv</a>; the survival curves "
        "in <a href='survival_curves.csv'>survival_curves.csv</a>. f50 per condition:</p>"
        + pivot_html(threshold_pivot(th, facets))
    )


PROVENANCE_KEYS = (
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


def _provenance_block(prov: dict) -> str:
    e = html.escape
    short = rounded({k: prov.get(k) for k in PROVENANCE_KEYS if k in prov})
    return (
        f"<pre>{e(json.dumps(short, indent=1))}</pre>"
        "<details><summary>config</summary>"
        f"<pre>{e(prov.get('config_text', ''))}</pre></details>"
        "<details><summary>model reading</summary>"
        f"<pre>{e(json.dumps(prov.get('models', {}), indent=1))}</pre></details>"
    )


STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
    "line-height:1.4}table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
    "padding:4px 8px;font-size:13px;vertical-align:top}th{background:#f2f2f2}"
    "figure{margin:1.5em 0}figure img{max-width:100%;display:block}figcaption{font-size:13px;"
    "color:#333;max-width:900px}pre{background:#f4f4f4;padding:1em;overflow:auto;"
    "font-size:12px}nav ol{columns:2}.note{padding:.5em}"
)


def _figure_html(f: Figure, out_svgs: bool) -> str:
    e = html.escape
    svg = Path(f.file).with_suffix(".svg").name
    link = f" <a href='{e(svg)}'>SVG</a>" if f.svg and out_svgs else ""
    return (
        f"<figure id='fig-{e(Path(f.file).stem)}'><img src='{e(f.file)}' alt='{e(f.title)}: "
        f"{e(f.caption)}'><figcaption><b>{e(f.title)}.</b> {e(f.caption)}{link}</figcaption>"
        "</figure>"
    )


def _page(name: str, df: pd.DataFrame, status, figs: list[Figure], blocks: dict, src: str):

    e = html.escape
    banner = []
    if status is not None and not status["complete"]:
        banner.append(
            f"<p class='note' style='background:#fdd'><b>partial: {status['walkers_done']} "
            f"of {status['n_walkers']} walkers</b> (the sweep has not finished; every "
            "estimate below is over the walkers done)</p>"
        )
    cal = [m for m in sorted(df.model.unique()) if is_calibrated(m)]
    if cal:
        banner.append(
            f"<p class='note' style='background:#ffe9b3'>⚠ <b>{e(', '.join(cal))}</b>: "
            "calibrated by CMA-ES to the paper's own push results, so its thresholds are "
            "fits, not evidence for the paper.</p>"
        )
    sections = []
    for key, heading in SECTIONS:
        mine = [f for f in figs if f.section == key]
        body = blocks.get(key, "")
        if not mine and not body:
            continue  # the dataset has nothing to say on this question
        sections.append((key, heading, body + "".join(_figure_html(f, True) for f in mine)))
    toc = "".join(f"<li><a href='#{k}'>{e(h)}</a></li>" for k, h, _ in sections)
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>flexwalk report: {e(name)}</title><style>{STYLE}</style></head><body>",
        f"<h1>flexwalk report: {e(name)}</h1>",
        *banner,
        f"<p>{len(df)} walkers. {e(src)}. A walker 'survives' when it is still walking at the "
        "end of the run. Angles are multiples of π rad, forces in N, times in s. Figures "
        "that aggregate say over what; sweeps over several model readings, windows or "
        "parameters are drawn one facet per value, never pooled.</p>",
        f"<nav><h2>Contents</h2><ol>{toc}</ol></nav>",
    ]
    for key, heading, body in sections:
        parts.append(f"<section id='{key}'><h2>{e(heading)}</h2>{body}</section>")
    parts.append("</body></html>")
    return "\n".join(parts)
