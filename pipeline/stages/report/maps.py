"""The robustness maps: P(walk) over push force x onset phase, one small multiple per phi_m,
one figure per push duration (never pooled over either), and the paper's three phi_m side by
side (README's first figure, docs/figures/default_maps.png)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from kernels.params import PI
from pipeline.axes import DURATION, FORCE, PHASE
from pipeline.stages.report.push import Facet, pwalk_map, ticks
from pipeline.stages.report.style import Figure, pi_text, plt, save

PAPER_FORCES_N = (20.0, 150.0)  # the seed's forward thresholds: unmodulated, with phi_m = 0


def fig_robustness_maps(df: pd.DataFrame, fc: Facet) -> list[Figure]:
    """The robustness maps: P(walk) over push force x onset phase, one small multiple per
    phi_m, one figure per push duration (never pooled over either), and the paper's three
    phi_m at its 0.5 s push side by side; the seed's 20 N and 150 N marked."""
    if df[PHASE].nunique() < 2 or df[FORCE].nunique() < 2:
        return []
    figs = []
    n = int(df.groupby([df[FORCE], df[PHASE], df[DURATION], df.phi_m_rad]).size().max())
    for dur in np.sort(df[DURATION].unique()):
        g = df[df[DURATION] == dur]
        phims = list(np.sort(g.phi_m_rad.unique()))
        name = _maps(g, phims, dur, fc, f"robustness_maps_dur{dur:g}{fc.tag}", ncols=4)
        cap = _maps_caption(dur, n, fc.source, "one panel per φ_m")
        figs.append(Figure(name, "maps", f"Robustness maps, {dur:g} s push{fc.title}", cap, True))
    paper = [PI * x for x in (0.05, 0.0, 0.08)]
    g = df[df[DURATION] == 0.5]
    have = [pm for pm in paper if np.isclose(g.phi_m_rad, pm).any()]
    if len(have) == 3:  # the paper's conditions: no modulation, extended, flexed
        name = _maps(g, have, 0.5, fc, f"robustness_maps{fc.tag}", ncols=3)
        cap = _maps_caption(0.5, n, fc.source, "the paper's three φ_m (0.05π: no modulation)")
        figs.insert(0, Figure(name, "maps", f"Robustness maps: the paper's conditions{fc.title}",
                              cap, True))  # fmt: skip
    return figs


def _maps_caption(dur: float, n: int, source: str, panels: str) -> str:
    return (
        f"P(walk) over push force (forward positive) × onset phase (the phase of leg A's gait "
        f"cycle at which the push begins), {dur:g} s pushes, {panels}, φ_m for the window "
        f"after onset; a cell holds at most {n} walker(s): with one it is walking (1, yellow) "
        f"or fallen (0, dark purple). Dotted lines: the seed's 20 N, dashed: its 150 N, both "
        f"directions. {source}."
    )


def _maps(g: pd.DataFrame, phims: list, dur: float, fc: Facet, name: str, ncols: int) -> str:
    """One figure of P(walk) maps, a panel per phi_m in `phims`, `ncols` to a row."""
    ncols = min(ncols, len(phims))
    nrows = -(-len(phims) // ncols)
    fig, axs = plt().subplots(nrows, ncols, figsize=(3.4 * ncols + 1.6, 2.8 * nrows + 0.4),
                              squeeze=False, sharex=True, sharey=True)  # fmt: skip
    im = None
    for k, ax in enumerate(axs.flat):
        if k >= len(phims):
            ax.set_axis_off()
            continue
        pm = phims[k]
        h = g[np.isclose(g.phi_m_rad, pm)]
        im = pwalk_map(ax, h, FORCE, PHASE)
        xs, ys = np.sort(h[FORCE].unique()), np.sort(h[PHASE].unique())
        round_ = [i for i, v in enumerate(xs) if v % 100 == 0]  # -200, -100, 0, 100, 200 N
        if len(round_) >= 3:
            ax.set_xticks(round_, [f"{xs[i]:g}" for i in round_], fontsize=10)
        else:
            ticks(ax.set_xticks, ax.set_xticklabels, xs, None, max_ticks=5, fontsize=10)
        ticks(ax.set_yticks, ax.set_yticklabels, ys, lambda v: f"{v:.2f}", 5, 10)
        for f in PAPER_FORCES_N:
            for side in (f, -f):
                if xs.min() <= side <= xs.max():
                    ax.axvline(np.interp(side, xs, np.arange(len(xs))), color="white", lw=1.0,
                               ls="--" if f == 150.0 else ":")  # fmt: skip
        ax.set_title(f"φ_m = {pi_text(pm)}, {dur:g} s push", fontsize=10)
        if k // ncols == nrows - 1 or k + ncols >= len(phims):
            ax.set_xlabel("push force (N), forward +", fontsize=10)
        if k % ncols == 0:
            ax.set_ylabel("onset phase (cycle)", fontsize=10)
    right = 1.0 - 1.3 / (3.4 * ncols + 1.6)  # 1.3 in for the colour bar and its labels
    fig.tight_layout(rect=(0, 0, right, 1))
    if im is not None:
        cax = fig.add_axes((right + 0.02, 0.2, 0.15 / (3.4 * ncols + 1.6), 0.6))
        bar = fig.colorbar(im, cax=cax)
        bar.set_label("P(walk)", fontsize=10)
        bar.ax.tick_params(labelsize=10)
    return save(fig, fc.out, name, svg=True)
