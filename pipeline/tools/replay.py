"""`flexwalk replay DIR WALKER_ID`: re-run one walker of a dataset, bit for bit.

A dataset row holds every axis value of its walker (`pipeline.axes`), and the dataset's
provenance holds the model readings, dt, the warm-up length, the horizon, the thresholds
and the early exit. Replay rebuilds the walker from its row alone (so it works for grid,
random, union and adaptive sweeps alike), runs the reading's warm-up again (deterministic,
so the same snapshots), and sends that one walker through the sweep's own `run_chunk`. The
kernel is lane-invariant bit for bit, so the replayed row equals the dataset's row.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from kernels.backend import Backend
from kernels.params import Reading, reading_from_dict
from pipeline.scenario import row_values as walker_values
from pipeline.stages import store
from pipeline.stages.classify import Thresholds
from pipeline.stages.run import EarlyExit, run_chunk
from pipeline.stages.trace import trace_frame
from pipeline.stages.warmup import Warmup, run_warmup


class ReplayError(ValueError):
    """The dataset or the walker cannot be replayed; the message says why."""


def walker_row(results: str | Path, walker_id: int) -> pd.Series:
    """The dataset's row of `walker_id` (ReplayError if there is none)."""
    if not 0 <= int(walker_id) < 2**63:  # walker ids are int64 from 0
        raise ReplayError(f"{results}: no walker {walker_id} in this dataset (ids are 0 and up)")
    df = pd.read_parquet(results, filters=[("walker_id", "==", int(walker_id))])
    if df.empty:
        raise ReplayError(f"{results}: no walker {walker_id} in this dataset")
    return df.iloc[0]


def _setup(results: str | Path, model: str) -> tuple[Reading, dict]:
    prov = store.provenance(results)
    if model not in prov.get("models", {}):
        raise ReplayError(f"{results}: the provenance has no model reading {model!r}")
    return reading_from_dict(prov["models"][model], f"{results}: models.{model}"), prov


def replay(
    results: str | Path, walker_id: int, backend: Backend, trace_dt: float | None = None
) -> tuple[pd.DataFrame, Warmup]:
    """(the replayed row as a one-row DataFrame in the dataset's columns, the warm-up).
    With `trace_dt` (s) the walker's trace from its onset is in ``df.attrs["trace"]`` as
    a tidy frame (`stages.trace.trace_frame`)."""
    row = walker_row(results, walker_id)
    values = walker_values(row)
    reading, prov = _setup(results, str(values["model"][0]))
    th = Thresholds.from_dict(prov.get("thresholds", {}))
    dt, horizon = float(prov["dt_s"]), float(prov["horizon_s"])
    warm = run_warmup(reading, backend, dt, float(prov["warmup_s"]), th.h_fall_m)
    ee = prov.get("early_exit", {})
    early = EarlyExit(float(ee["eps"]), int(ee["strides"])) if ee.get("on") else EarlyExit()
    every = max(1, int(round(trace_dt / dt))) if trace_dt else 0
    df = run_chunk(
        warm,
        values,
        np.array([0]),
        horizon,
        th,
        backend,
        walker_ids=np.array([int(walker_id)]),
        early_exit=early,
        trace_every=every,
        friction=bool(prov.get("friction_check", False)),
    )
    if every:
        df.attrs["trace"] = trace_frame(df.attrs["trace"], reading)
    return df, warm


def differences(replayed: pd.DataFrame, row: pd.Series) -> list[str]:
    """The dataset columns where the replayed walker differs from the stored row (bit for
    bit; NaN equals NaN)."""
    out = []
    for c in replayed.columns:
        a, b = replayed[c].iloc[0], row[c]
        if isinstance(a, float | np.floating) and isinstance(b, float | np.floating):
            same = (np.isnan(a) and np.isnan(b)) or float(a) == float(b)
        else:
            same = str(a) == str(b)
        if not same:
            out.append(f"{c}: dataset {b!r}, replay {a!r}")
    return out


__all__ = ["ReplayError", "differences", "replay", "walker_row", "walker_values"]
