"""The seed's Fig. 3 drawn from the walkers the sweep traced (``_fig3.parquet``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from kernels.blocks.biped import BIPED
from kernels.params import PI, Params
from pipeline.analysis.thresholds import FIG3_PANELS as PANELS
from pipeline.stages.report.draw import (
    draw_knee,
    draw_sticks,
    posture_neurons,
    touchdowns,
    walker_summary,
)
from pipeline.stages.report.style import LEG_COLORS, Figure, pi_text, plt, save, slug


def fig_paper3(
    out: Path, traces: pd.DataFrame, model: str, prov: dict, source: str
) -> list[Figure]:
    """Fig. 3a-d from the walkers the sweep recorded (``_fig3.parquet``): unmodulated and
    modulated walkers under the same push, for one model reading. Nothing is simulated."""

    p = prov.get("models", {}).get(model, {}).get("params", {})
    seg = Params()  # the reading's own lengths, else the seed's (B.1)
    lengths = tuple(p.get(k, getattr(seg, k)) for k in ("l1", "l2", "l3", "l4"))
    mine = traces[traces.model == model]
    tag_model = "" if traces.model.nunique() == 1 else f"_{slug(model)}"
    figs = []
    for tag, _, phim in PANELS:
        panel = mine[mine.panel == tag]
        if panel.empty:
            continue
        force = float(panel.force_N.iloc[0])
        fig, axes = plt().subplots(
            3, 1, figsize=(11, 8.5), gridspec_kw={"height_ratios": [1, 1, 1]}
        )
        axes[0].sharex(axes[1])  # the two walkers on one x range
        for ax, modulated in ((axes[0], False), (axes[1], True)):
            tr = panel[panel.modulated == modulated]
            summ = walker_summary(tr)
            on, pm = summ["push"]["onset_s"], summ["push"]["phi_m_rad"]
            lab = (
                f"φ_m = {pi_text(pm)} for {summ['push']['window_s']:g} s"
                if modulated
                else f"φ_c = {pi_text(summ['phi_normal_rad'])} throughout"
            )
            seg = tr[(tr.t_s >= on - 1.0) & (tr.t_s <= on + 4.0)]
            draw_sticks(ax, seg, summ, every_s=0.08, lengths=lengths)
            dur = summ["push"]["duration_s"]
            ax.set_title(f"{force:+.0f} N for {dur:g} s, {lab}: {summ['outcome']}", fontsize=10)
            if modulated:
                draw_knee(axes[2], tr[(tr.t_s >= on - 2.0) & (tr.t_s <= on + 5.0)], summ)
        axes[2].set_title(
            "knee angle of leg A, modulated walker (● at BSP, dotted φ_c)", fontsize=10
        )
        # deferred: loads PIL, matplotlib
        from matplotlib.lines import Line2D

        axes[0].legend(
            handles=[
                Line2D([], [], color=LEG_COLORS["a"], label="leg A"),
                Line2D([], [], color=LEG_COLORS["b"], label="leg B"),
                Line2D([], [], color="k", label="push onset"),
            ],
            fontsize=10,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            frameon=False,
        )
        fig.tight_layout()
        name = save(fig, out, f"fig3{tag}{tag_model}")
        letters = tag.replace("_", "–")
        cap = (
            f"The seed's Fig. 3{letters}, from two walkers this sweep traced ({model}): the same "
            f"{force:+.0f} N push for 0.5 s, unmodulated (top) and with φ_m = {pi_text(phim)} "
            "for the window (middle): stick figures every 0.08 s from 1 s before the onset "
            "(leg A blue, leg B orange); bottom: the modulated walker's knee angle (● at BSP, "
            "dotted: φ_c). The force is the seed's 150 N, or the largest the modulated walker "
            f"survived in this sweep at the first onset phase. {source}."
        )
        figs.append(Figure(name, "paper", f"Fig. 3{letters}, {model}", cap))
    return figs


def fig_boundary(out: Path, traces: pd.DataFrame, prov: dict, source: str) -> list[Figure]:
    """Stick figures of the boundary walkers the sweep traced (``_boundary.parquet``): per
    paper condition, the walking and the fallen walker whose force lies nearest its f50."""

    figs = []
    for model, mine in traces.groupby("model", sort=True):
        p = prov.get("models", {}).get(model, {}).get("params", {})
        seg = Params()
        lengths = tuple(p.get(k, getattr(seg, k)) for k in ("l1", "l2", "l3", "l4"))
        ids = list(dict.fromkeys(mine.walker_id))  # in the recorded order
        if not ids:
            continue
        fig, axes = plt().subplots(len(ids), 1, figsize=(11, 1.55 * len(ids) + 0.3), squeeze=False)
        for ax, wid in zip(axes[:, 0], ids, strict=True):
            tr = mine[mine.walker_id == wid]
            r = tr.iloc[0]
            on = float(r.onset_s)
            summ = {"push": {"onset_s": on}}
            seg_t = tr[(tr.t_s >= on - 0.3) & (tr.t_s <= on + 3.5)]
            draw_sticks(ax, seg_t, summ, every_s=0.08, lengths=lengths)
            ax.set_title(
                f"{r.condition}: walker {int(wid)}, {abs(r.force_N):g} N at phase "
                f"{r.onset_phase:.3f} (f50 {r.f50_N:.1f} N): {str(r.outcome).replace('_', ' ')}",
                fontsize=10,
                loc="left",
            )
            ax.set_xlabel("")
            ax.set_ylabel("y (m)", fontsize=10)
            ax.tick_params(labelsize=10)
        axes[-1, 0].set_xlabel("x (m)", fontsize=10)
        fig.tight_layout()
        tag = "" if traces.model.nunique() == 1 else f"_{slug(model)}"
        name = save(fig, out, f"boundary_strips{tag}")
        cap = (
            f"The boundary walkers of {model}: per paper condition (0.5 s pushes), the walking "
            "and the fallen walker whose force lies nearest the condition's f50, each drawn "
            "every 0.08 s from 0.3 s before its push (black line) to 3.5 s after (leg A "
            "blue, leg B orange). Each is the dataset's own walker, replayed by the sweep; "
            f"the table above gives the command that replays it. {source}."
        )
        figs.append(Figure(name, "boundary", f"Walkers on the boundary, {model}", cap))
    return figs


def fig_gate(out: Path, traces: pd.DataFrame, model: str, prov: dict, source: str) -> list[Figure]:
    """The posture controller at work over the two strides before the push, from the
    unmodulated Fig. 3 walker: the seed's neural gate g(g(u13) - g(u14)) (leg A) and
    g(g(u15) - g(u16)) (leg B), the reading's own gate where it is a latch, and the knee
    angles with the touchdowns (BSP) marked."""

    mine = traces[(traces.model == model) & (traces.panel == "a_b") & (~traces.modulated)]
    if mine.empty:
        return []
    on = float(mine.onset_s.iloc[0])
    tr = mine[(mine.t_s >= on - 1.4) & (mine.t_s <= on)]
    if len(tr) < 10:
        return []
    gate = prov.get("models", {}).get(model, {}).get("variant", {}).get("gate", "literal")
    t = tr.t_s.to_numpy()

    def g(z):
        return (np.asarray(z) > 0).astype(float)

    (a13, a14), (b15, b16) = (posture_neurons(tr, leg.key) for leg in BIPED.legs)
    neural_a = g(g(a13) - g(a14))
    neural_b = g(g(b15) - g(b16))
    fig, (ax0, ax1) = plt().subplots(2, 1, figsize=(9, 4.6), sharex=True)
    ax0.step(
        t, neural_a + 1.2, where="post", color=LEG_COLORS["a"], label="leg A: g(g(u13) − g(u14))"
    )
    ax0.step(t, neural_b, where="post", color=LEG_COLORS["b"], label="leg B: g(g(u15) − g(u16))")
    if gate not in ("literal", "swap"):
        ax0.step(t, tr.latch_a + 1.2, where="post", color="k", ls=":", lw=1, label="latch (used)")
        ax0.step(t, tr.latch_b, where="post", color="k", ls=":", lw=1)
    ax0.set_yticks([0, 1, 1.2, 2.2], ["B shut", "B open", "A shut", "A open"], fontsize=10)
    ax0.legend(fontsize=10, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    for leg, col in (("a", LEG_COLORS["a"]), ("b", LEG_COLORS["b"])):
        ax1.plot(t, tr[f"knee_{leg}_rad"] / PI, color=col, lw=1, label=f"knee {leg.upper()}")
        tds = touchdowns(tr, leg)
        tds = tds[(tds >= t[0]) & (tds <= t[-1])]
        ax1.plot(tds, np.interp(tds, t, tr[f"knee_{leg}_rad"]) / PI, "o", color=col, ms=4)
        for x in tds:
            ax0.axvline(x, color=col, lw=0.5, alpha=0.5)
    ax1.axhline(float(mine.phi_normal_rad.iloc[0]) / PI, color="k", ls=":", lw=1, label="φ_c")
    ax1.set_ylabel("knee (π rad)", fontsize=10)
    ax1.set_xlabel("t (s)", fontsize=10)
    ax1.legend(fontsize=10, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    tag = "" if traces.model.nunique() == 1 else f"_{slug(model)}"
    name = save(fig, out, f"gate{tag}")
    used = (
        "the neural gate is the one this reading uses"
        if gate in ("literal", "swap")
        else f"this reading's gate is a kinematic latch ('{gate}', dotted), the neural signal "
        "drawn beside it for comparison"
    )
    cap = (
        f"The posture controller of {model} over the two strides before the push (the "
        "unmodulated Fig. 3 walker): top, the seed's gate of Eq. 2 for each leg (open: the "
        f"knee spring pulls toward φ_c); {used}. Bottom: the knee angles, ● at each leg's "
        "touchdown (the beginning of stance), vertical lines the touchdowns, dotted φ_c. "
        f"{source}."
    )
    return [Figure(name, "paper", f"The posture gate at work, {model}", cap)]
