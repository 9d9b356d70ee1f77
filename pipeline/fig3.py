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

from . import store
from .analysis.thresholds import FIG3_PANELS as PANELS
from .analysis.thresholds import largest_survived, rescue_forces
from .axes import DEFAULTS
from .classify import Thresholds
from .simulate import simulate_one
from .warmup import Warmup


def fig3_forces(df: pd.DataFrame) -> tuple[float, float]:
    """(forward, backward) forces (N) of Fig. 3 for one model's rows of a dataset; only the
    rows of Fig. 3's own modulations take part (a random sweep has a condition per walker)."""
    own = np.zeros(len(df), dtype=bool)
    for _, _, phim in PANELS:
        own |= np.isclose(df.phi_m_rad.to_numpy(), phim)
    th = largest_survived(df[own], ["phi_m_rad", "onset_phase", "push_duration_s"])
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
                    push_duration_s=DEFAULTS["push_duration_s"],
                    window_s=DEFAULTS["window_s"],
                    outcome=summ["outcome"],
                    phi_normal_rad=w.reading.params.phi_normal,
                )
                rows.append(tr)
    traces = pd.concat(rows, ignore_index=True)
    traces["outcome"] = traces.outcome.astype(str)
    return store.write_fig3(out, traces, provenance)


__all__ = ["PANELS", "fig3_forces", "record_fig3"]
