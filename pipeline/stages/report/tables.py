"""The report's tables: the paper against flexwalk, f50 per condition, the outcomes and the
boundary walkers, and the facets the figures are drawn apart for."""

from __future__ import annotations

import html
import shlex
from pathlib import Path

import numpy as np
import pandas as pd

from kernels.params import PI
from pipeline.analysis.thresholds import FIG3_FORCE_N, PAPER, PaperClaim
from pipeline.axes import is_dynamic, label
from pipeline.stages.classify import OUTCOMES
from pipeline.stages.report.push import default_duration, f50_text
from pipeline.stages.report.style import val_text


def facet_columns(df: pd.DataFrame) -> list[str]:
    """Swept axes that the figures are drawn apart for (never pooled): the model reading,
    the window and any ``params.*`` or ``weights.*`` axis, where the dataset has more than
    one value."""
    dyn = sorted(c for c in df.columns if is_dynamic(c))
    cols = ["model", "window_s"] + dyn
    return [c for c in cols if c in df.columns and df[c].nunique() > 1]


def facet_groups(df: pd.DataFrame, facets: list[str]) -> list[tuple[dict, pd.DataFrame]]:
    if not facets:
        return [({}, df)]
    return [
        (dict(zip(facets, k if isinstance(k, tuple) else (k,), strict=True)), g)
        for k, g in df.groupby(facets, observed=True, sort=True)
    ]


def _row(tg: pd.DataFrame, c: PaperClaim, dur: float | None):
    t = tg[
        (tg.direction == c.direction)
        & np.isclose(tg.phi_m_rad, c.phi_m_over_pi * PI)
        & (tg.push_duration_s == dur)
    ]
    return None if t.empty else t.iloc[0]


def _interval_text(r) -> str:
    lo, hi = r.f50_ci_low_N, r.f50_ci_high_N
    return f"[{'−∞' if not np.isfinite(lo) else f'{lo:.1f}'}, {'∞' if not np.isfinite(hi) else f'{hi:.1f}'}]"


def _sign(c: PaperClaim, r, base) -> str:
    """Does flexwalk show the claim's sign, beyond its intervals? 'falls': the seed's Fig. 3
    push (150 N) topples the unmodulated walker: the whole f50 interval lies below it.
    'rescue': the modulation raises f50: 'yes' where the modulated interval lies above the
    unmodulated one, 'direction only' where the f50 is higher but the intervals meet. A
    condition whose P(walk) crosses one half more than once has no threshold to compare."""
    if r is None or not np.isfinite(r.f50_N):
        return "n/a"
    if getattr(r, "n_crossings", 1) > 1:
        return f"not a threshold: P(walk) crosses ½ {int(r.n_crossings)} times"
    if c.check == "falls":
        ok = np.isfinite(r.f50_ci_high_N) and r.f50_ci_high_N < FIG3_FORCE_N and r.fit != "all_walk"
        where = "below" if ok else "not below"
        return f"{'yes' if ok else 'no'}: f50 interval {_interval_text(r)} {where} {FIG3_FORCE_N:g} N (Fig. 3 push)"
    if base is None or not np.isfinite(base.f50_N):
        return "n/a (no unmodulated f50)"
    if r.f50_N <= base.f50_N:
        return f"no: f50 {r.f50_N:.1f} ≤ {base.f50_N:.1f} N unmodulated"
    apart = np.isfinite(r.f50_ci_low_N) and r.f50_ci_low_N > base.f50_ci_high_N
    verdict = "yes" if apart else "direction only"
    rel = "above" if apart else "overlaps"
    return (
        f"{verdict}: {_interval_text(r)} {rel} {_interval_text(base)} unmodulated "
        f"(f50 {r.f50_N:.1f} > {base.f50_N:.1f} N)"
    )


def _ratio(c: PaperClaim, r) -> str:
    if r is None or not np.isfinite(r.f50_N) or r.f50_N <= 0:
        return "n/a"
    if not c.threshold:
        return f"n/a (the seed names {c.force_N:g} N as a tested push, not a threshold)"
    bound = "≥ " if r.fit == "all_walk" else ""
    return f"{bound}{r.f50_N / c.force_N:.2f} (f50 / {c.force_N:g} N)"


def summary_table(th: pd.DataFrame, facets: list[str] | None = None) -> pd.DataFrame:
    """The seed's claims as it states them, against flexwalk: f50 with its interval and its
    coverage,
    the strict threshold, whether the sign is reproduced and the ratio of sizes; one row per
    claim and combination of the facet axes."""
    if th.empty or "direction" not in th:
        return pd.DataFrame({"condition": ["no pushes in this sweep"]})
    dur = default_duration(th)
    rows = []
    for key, tg in facet_groups(th, facets or []):
        for c in PAPER:
            r = _row(tg, c, dur)
            base = _row(tg, PAPER[0] if c.direction == "forward" else PAPER[2], dur)
            if r is None:
                ours, strict = "not in this sweep", ""
            else:
                ours = f50_text(r)
                cens = "≥ " if r.censored else ""
                strict = f"{cens}{r.largest_survived_N:g} N (upper edge {r.upper_edge_N:g} N)"
            rows.append(
                {
                    **{label(k): val_text(v) for k, v in key.items()},
                    "condition": c.label,
                    "the seed states": c.states,
                    "where": c.where,
                    "flexwalk f50 [interval] at its coverage": ours,
                    "flexwalk strict threshold": strict,
                    "sign reproduced": _sign(c, r, base),
                    "size ratio": _ratio(c, r),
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
            "f50 [interval] at coverage": [f50_text(r) for r in th.itertuples()],
        }
    )
    cols = [*facets, "φ_m / π"]
    return t.pivot_table(
        index=cols,
        columns=["direction", "push_duration_s"],
        values="f50 [interval] at coverage",
        aggfunc="first",
    )


def pivot_html(p: pd.DataFrame) -> str:
    """The pivot as a table with one header row per column level and no empty rows."""
    if p.empty:
        return ""
    e = html.escape
    names = list(p.index.names)
    head = "".join(f"<th>{e(str(n))}</th>" for n in names)
    lines = [
        "<table><thead><tr>"
        + head
        + "".join(f"<th>{e(d)}, {dur:g} s push</th>" for d, dur in p.columns)
        + "</tr></thead><tbody>"
    ]
    for idx, row in p.iterrows():
        idx = idx if isinstance(idx, tuple) else (idx,)
        cells = "".join(f"<td>{e(val_text(v))}</td>" for v in idx)
        cells += "".join(f"<td>{e('' if pd.isna(v) else str(v))}</td>" for v in row)
        lines.append(f"<tr>{cells}</tr>")
    return "\n".join(lines) + "</tbody></table>"


def outcomes_html(df: pd.DataFrame) -> str:
    """Walkers per outcome, one header row."""
    counts = df.outcome.value_counts().reindex(list(OUTCOMES), fill_value=0)
    rows = "".join(
        f"<tr><td>{html.escape(o.replace('_', ' '))}</td><td>{int(n)}</td></tr>"
        for o, n in counts.items()
    )
    return f"<table><thead><tr><th>outcome</th><th>walkers</th></tr></thead>{rows}</table>"


def table_html(t: pd.DataFrame) -> str:
    return t.to_html(index=False, escape=True, border=0, justify="left")


def replay_command(results: str | Path, walker_id: int) -> str:
    """The shell command that re-runs one walker of the dataset `results`: its absolute
    path, quoted for the shell (a path with spaces, a report read from another folder)."""
    return f"flexwalk replay {shlex.quote(str(Path(results).resolve()))} {int(walker_id)}"


BOUNDARY_FIELDS = (
    "f50_N",
    "walker_id",
    "force_N",
    "onset_phase",
    "outcome",
    "distance_from_f50_N",
    "replay",
)


def boundary_html(bw: pd.DataFrame, per_condition: int = 4, max_rows: int = 60) -> str:
    """The walkers nearest each condition's f50, with the command that replays each."""
    if bw.empty:
        return ""
    e = html.escape
    keys = [c for c in bw.columns if c not in BOUNDARY_FIELDS]
    rows = bw.groupby(keys, sort=False, dropna=False).head(per_condition).head(max_rows)
    lines = [
        "<p>Per condition and direction, the walking and the fallen walkers whose force lies "
        "nearest its f50: the cases on the boundary. Each command re-runs that walker bit for "
        "bit (<code>--plot FILE.png</code> draws it, <code>--trace FILE.parquet</code> keeps "
        "its trace). All of them are in <a href='boundary_walkers.csv'>boundary_walkers.csv"
        "</a>.</p><table><thead><tr>"
        + "".join(f"<th>{e(label(c))}</th>" for c in keys)
        + "<th>|F| (N)</th><th>phase</th><th>outcome</th><th>replay</th></tr></thead>"
    ]
    for _, r in rows.iterrows():
        cells = "".join(f"<td>{e(val_text(r[c]))}</td>" for c in keys)
        lines.append(
            f"<tr>{cells}<td>{abs(r.force_N):g}</td><td>{r.onset_phase:.3f}</td>"
            f"<td>{e(r.outcome)}</td><td><code>{e(r.replay)}</code></td></tr>"
        )
    return "\n".join(lines) + "</table>"


def grid_text(f: pd.Series) -> str:
    steps = np.unique(np.round(np.diff(np.sort(f.abs().unique())), 6))
    return f"steps of {', '.join(f'{x:g}' for x in steps[:3])} N" if len(steps) else "one force"


def rounded(x, digits: int = 6):
    """Floats of a JSON-like object to `digits` significant digits (for reading, not reuse)."""
    if isinstance(x, float):
        return float(f"{x:.{digits}g}")
    if isinstance(x, dict):
        return {k: rounded(v, digits) for k, v in x.items()}
    if isinstance(x, list):
        return [rounded(v, digits) for v in x]
    return x
