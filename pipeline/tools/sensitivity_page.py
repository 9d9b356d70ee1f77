"""The sensitivity study's figure and page ("what the result depends on"):
`pipeline.tools.sensitivity` writes them beside sensitivity.csv."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

# `cfg` below is a `pipeline.tools.sensitivity.SensitivityConfig` (not imported: that module
# imports this one)
SensitivityConfig = Any


def figure(res: pd.DataFrame, path: Path, cfg: SensitivityConfig) -> None:
    """Per output a panel: Morris mu* against sigma (a factor's name at its point), or the
    Sobol' S1 and ST as ranked bars with their intervals."""
    # deferred: loads matplotlib
    from pipeline.stages.report.style import OKABE_ITO, plt

    outs = list(dict.fromkeys(res.output))
    n = len(outs)
    cols = min(n, 4)
    fig, axs = plt().subplots(
        -(-n // cols), cols, figsize=(4.2 * cols, 3.6 * -(-n // cols)), squeeze=False
    )
    for ax, o in zip(axs.ravel(), outs, strict=False):
        r = res[res.output == o]
        if cfg.design.method == "morris":
            ax.scatter(r.mu_star, r.sigma, s=14, color=OKABE_ITO["blue"])
            for t in r.nlargest(3, "mu_star").itertuples():
                ax.annotate(t.factor.split(".", 1)[1], (t.mu_star, t.sigma), fontsize=10)
            ax.set_xlabel("μ* (mean |effect|)", fontsize=10)
            ax.set_ylabel("σ (spread of effects)", fontsize=10)
        else:
            key = "ST" if r.ST.notna().any() else "S1"  # a given-data fit has S1 only
            r = r.sort_values(key, ascending=False).head(8)
            pos = np.arange(len(r))
            ax.barh(pos, r.ST.fillna(0), color=OKABE_ITO["sky_blue"], label="ST")
            ax.barh(pos, r.S1, height=0.4, color=OKABE_ITO["blue"], label="S1")
            ax.set_yticks(pos, [f.split(".", 1)[1] for f in r.factor], fontsize=10)
            ax.invert_yaxis()
            ax.set_xlabel("Sobol' index", fontsize=10)
        ax.set_title(f"{o} ({int(r.n_used.iloc[0])} of {int(r.n_of.iloc[0])})", fontsize=10)
    for ax in axs.ravel()[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt().close(fig)


TOP = 5  # factors per output on the page


def page(res: pd.DataFrame, cfg: SensitivityConfig, y: pd.DataFrame) -> str:
    """The study's page, "what the result depends on": per output its `TOP` factors with
    their index and interval, the figure, and how the points were made and counted."""
    morris = cfg.design.method == "morris"
    key = "mu_star" if morris else "S1"
    rows = []
    for o, g in res.groupby("output", sort=False):
        g = (
            g[g[key].notna()]
            .sort_values("ST" if not morris and g.ST.notna().any() else key, ascending=False)
            .head(TOP)
        )
        cells = "; ".join(
            f"{t.factor} {getattr(t, key):.3g} [{getattr(t, key + '_ci_low'):.3g}, "
            f"{getattr(t, key + '_ci_high'):.3g}]"
            for t in g.itertuples()
        )
        rows.append(
            f"<tr><td>{html.escape(str(o))}</td><td>{html.escape(cells or 'no index')}</td></tr>"
        )
    walks = int(np.nansum(y["walks"])) if "walks" in y else "?"
    what = (
        "μ*, the mean absolute elementary effect per the factor's whole range, [its 95 % "
        "bootstrap interval]"
        if morris
        else "S1, the first-order Sobol' index [95 %]"
    )
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(cfg.name)}: "
        "what the result depends on</title></head><body style='font-family:sans-serif;"
        f"max-width:60em'><h1>What the result depends on: {html.escape(cfg.name)}</h1>"
        f"<p>{html.escape(cfg.design.method)} over {len(cfg.design.names)} factors of "
        f"{html.escape(cfg.model)}, {len(y)} sample points, each a reading warmed up on its "
        f"own constants; {walks} of them walk. Per output its {TOP} largest: "
        f"{html.escape(what)}. A point that does not walk has no output but walks "
        "(pipeline/analysis/sensitivity.py says how each method counts it); "
        "sensitivity.csv has every factor.</p>"
        "<table border='1' cellpadding='4'><tr><th>output</th><th>factors</th></tr>"
        + "".join(rows)
        + "</table><p><img src='sensitivity.png' alt='indices per output' "
        "style='max-width:100%'></p></body></html>"
    )
