"""The paper's Fig. 3 walkers, recorded with the sweep so that the report only reads.

For each model reading of a sweep, four single walkers are traced from the sweep's own
warm-up (push onset at phase 0, leg A's touchdown, as in the paper's figure) over the sweep's
own horizon: a forward and a backward push, each unmodulated and modulated (phi_m = 0 and
0.08 pi for the paper's 2 s window). The forces are the paper's 150 N, or, where this dataset's
modulated walkers survive less, the largest force they survive (`analysis.thresholds.
rescue_forces`), so that the figure shows a rescue where the dataset has one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from kernels.backend import Backend
from pipeline.analysis.thresholds import FIG3_PANELS as PANELS
from pipeline.analysis.thresholds import (
    PAPER,
    boundary_walkers,
    largest_survived,
    rescue_forces,
    thresholds_table,
)
from pipeline.axes import AXIS, DEFAULTS, PHASE, axis_columns
from pipeline.scenario import row_values
from pipeline.stages import store
from pipeline.stages.classify import Thresholds
from pipeline.stages.trace import simulate_one
from pipeline.stages.warmup import Warmup

_PHI_M, _DURATION = AXIS["phi_m"], AXIS["push_duration_s"]  # Fig. 3's two condition axes


def fig3_forces(df: pd.DataFrame) -> tuple[float, float]:
    """(forward, backward) forces (N) of Fig. 3 for one model's rows of a dataset; only the
    rows of Fig. 3's own modulations take part (a random sweep has a condition per walker)."""
    own = np.zeros(len(df), dtype=bool)
    for _, _, phim in PANELS:
        own |= np.isclose(df.phi_m_rad.to_numpy(), phim)
    th = largest_survived(df[own], [_PHI_M.column, PHASE, _DURATION.column])
    return rescue_forces(th) if not th.empty else (150.0, -150.0)


def record_fig3(
    out: str | Path,
    warm: dict[str, Warmup],
    backend: Backend,
    horizon_s: float,
    thresholds: Thresholds,
    provenance: dict,
) -> Path:
    """Trace the Fig. 3 walkers of every model reading into ``out/_fig3.parquet``."""
    df = store.read_dataset(out)
    rows = []
    for model, w in warm.items():
        forces = fig3_forces(df[df.model == model])
        onset = w.t_touchdown  # phase 0 of the dataset's own warm-up
        for (panel, _, phim), force in zip(PANELS, forces, strict=True):
            for modulated, pm in ((False, w.reading.params.phi_normal), (True, phim)):
                summ, tr = simulate_one(
                    w.reading,
                    backend,
                    t_end=onset + horizon_s,
                    dt=w.dt,
                    onset_s=onset,
                    values={"force_N": force, "phi_m": pm},
                    transient_s=2.0,
                    thresholds=thresholds,
                )
                tr = tr.assign(
                    model=model,
                    panel=panel,
                    modulated=modulated,
                    force_N=force,
                    phi_m_rad=pm,
                    onset_s=onset,
                    push_duration_s=_DURATION.default,
                    window_s=DEFAULTS["window_s"],
                    outcome=summ["outcome"],
                    phi_normal_rad=w.reading.params.phi_normal,
                )
                rows.append(tr)
    traces = pd.concat(rows, ignore_index=True)
    traces["outcome"] = traces.outcome.astype(str)
    return store.write_fig3(out, traces, provenance)


def boundary_choice(df: pd.DataFrame) -> pd.DataFrame:
    """Per model reading and paper condition (`analysis.thresholds.PAPER`) at the default push
    duration: the walking and the fallen walker nearest its f50 (`boundary_walkers`)."""

    own = df[_DURATION.column].to_numpy() == _DURATION.default
    keep = np.zeros(len(df), dtype=bool)
    for c in PAPER:
        keep |= np.isclose(df[_PHI_M.column].to_numpy(), c.phi_m_over_pi * np.pi)
    d = df[own & keep]
    out = []
    for model, g in d.groupby("model", sort=True):
        th = thresholds_table(g, [_PHI_M.column])
        bw = boundary_walkers(g, th, [_PHI_M.column], k=1)
        if bw.empty:
            continue
        for c in PAPER:
            mine = bw[
                (bw.direction == c.direction) & np.isclose(bw.phi_m_rad, c.phi_m_over_pi * np.pi)
            ]
            out.append(mine.assign(model=model, condition=c.label))
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()


def record_boundary(
    out: str | Path,
    warm: dict[str, Warmup],
    backend: Backend,
    horizon_s: float,
    thresholds: Thresholds,
    provenance: dict,
    warmup_s: float,
) -> Path | None:
    """Trace the walkers of `boundary_choice` into ``out/_boundary.parquet``, each run
    again from its own row (`simulate_one` from its onset phase: bitwise the sweep's walker;
    its outcome must be the dataset's)."""

    df = store.read_dataset(out)
    df["outcome"] = df.outcome.astype(str)
    chosen = boundary_choice(df)
    if chosen.empty:
        return None
    rows = df.set_index("walker_id")
    traces = []
    for b in chosen.itertuples():
        row = rows.loc[b.walker_id]
        w = warm[str(row.model)]
        values = {k: v[0] for k, v in row_values(row).items()}
        summ, tr = simulate_one(
            w.reading,
            backend,
            t_end=float(row.onset_s) + horizon_s,
            dt=w.dt,
            values=values,
            thresholds=thresholds,
            warmup_s=warmup_s,
        )
        if summ["outcome"] != str(row.outcome):
            raise RuntimeError(
                f"walker {b.walker_id}: traced {summ['outcome']}, dataset {row.outcome}"
            )
        tr = tr[tr.t_s >= float(row.onset_s) - 0.5]
        axis_cols = {c: row[c] for c in axis_columns(df.columns) if c in row.index}
        traces.append(
            tr.assign(
                **axis_cols,
                walker_id=int(b.walker_id),
                condition=b.condition,
                direction=b.direction,
                onset_s=float(row.onset_s),
                outcome=str(row.outcome),
                f50_N=float(b.f50_N),
                phi_normal_rad=w.reading.params.phi_normal,
            )
        )
    return store.write_boundary(out, pd.concat(traces, ignore_index=True), provenance)


__all__ = ["PANELS", "boundary_choice", "fig3_forces", "record_boundary", "record_fig3"]
