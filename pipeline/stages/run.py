"""The run stage: per-walker kernel inputs from the axis table, one kernel call per chunk and
model reading, one dataset row per walker out (`pipeline.axes` declares both)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import pyarrow as pa

from kernels.backend import Backend, BackendSpec
from kernels.layout import HIP_X, DiscView
from kernels.params import PI
from pipeline import axes, scenario
from pipeline.stages.classify import OUTCOMES, Thresholds, outcome, recovered, summarize
from pipeline.stages.conditions import Cycles, twin_touchdowns, walker_cycles
from pipeline.stages.warmup import Warmup, unperturbed_touchdowns


@dataclass(frozen=True)
class EarlyExit:
    """Retire a walker as walking once it is back on the limit cycle: `strides` consecutive
    leg A touchdowns, after the push and the phi_m window, within `eps` (scaled distance,
    `kernels.events.settle`) of the cycle's section state. eps = 0: off."""

    eps: float = 0.0
    strides: int = 0

    @classmethod
    def from_settings(cls, st) -> EarlyExit:
        """The early exit a config's `[settings]` ask for (off when early_exit = false)."""
        return cls(st.early_exit_eps, st.early_exit_strides) if st.early_exit else cls()


def run_chunk(
    warm: Warmup,
    walkers: dict[str, np.ndarray],
    ids: np.ndarray,
    horizon_s: float,
    thresholds: Thresholds,
    backend: Backend,
    walker_ids: np.ndarray | None = None,
    early_exit: EarlyExit = EarlyExit(),
    trace_every: int = 0,
    friction: bool = False,
) -> pd.DataFrame:
    """Simulate walkers `ids` (rows of the walker table `walkers`) from their warm-start
    snapshots; `walker_ids` (default `ids`) label the rows.

    The kernel inputs come from `pipeline.scenario` (the one translation of axis values),
    the dataset columns from the axis table (`pipeline.axes`). Returns one row per walker
    with the axes, the outcome and the metrics (SI units), in `axes.schema` order. With
    `trace_every` > 0 the first walker's trace (packed rows every that many steps, from its
    onset) is in ``df.attrs["trace"]``. `friction`: measure the peak friction ratio (else its
    column is NaN)."""
    r = warm.reading
    cols = scenario.walker_columns({k: np.asarray(v)[ids] for k, v in walkers.items()}, len(ids))
    s, d, onset = scenario.start(warm, cols)
    # each walker's own limit cycle: its rhythm for the recovery test, and the early exit's
    cyc = walker_cycles(warm, cols, horizon_s, backend, thresholds.h_fall_m)
    p, e = _kernel_inputs(warm, cols, onset, s, cyc, thresholds, early_exit, friction)
    td0 = _touchdowns(d)
    s, d, tr = backend.simulate(
        r,
        s,
        p,
        e,
        d,
        int(round(horizon_s / warm.dt)),
        warm.dt,
        h_fall=thresholds.h_fall_m,
        trace_every=trace_every,
        n_trace=1 if trace_every else 0,
    )
    m = summarize(s, d, p)
    rec, t_rec = recovered(m, onset, cyc.step_s, thresholds)
    ids_out = ids if walker_ids is None else np.asarray(walker_ids)
    data = _axis_columns(cols, ids_out)
    metrics = {
        "onset_s": onset,
        "outcome": pd.Categorical(outcome(m, thresholds), categories=list(OUTCOMES)),
        "t_fall_s": m["t_fall_s"],
        "recovered": rec,
        "recovery_time_s": t_rec,
        **{k: m[k] for k in ("distance_m", "mean_speed_mps")},
        "n_steps": m["n_steps"].astype(np.int64),
        **{k: m[k] for k in SUMMARY_COLUMNS},
        "steps_to_fall": DiscView(d).pert_steps.astype(float),
        "touchdowns_to_fall": _touchdowns(d) - td0,
        "phase_shift": _phase_shifts(
            d, rec, warm, backend, onset, horizon_s, thresholds, cols, cyc
        ),
        "friction_ratio_peak": np.where(friction, m["friction_ratio_peak"], np.nan),
        "slip_m": m["slip_m"],
        "slip_steps": m["slip_steps"].astype(np.int64),
        "rcof_peak": m["rcof_peak"],
        "rcof_above_frac": m["rcof_above_frac"],
    }
    assert list(metrics) == [c.name for c in axes.OUTPUTS], "axes.OUTPUTS and run_chunk differ"
    gone = np.asarray(metrics["outcome"] == "diverged")  # a diverged state measures nothing
    for k in ("distance_m", "mean_speed_mps"):
        metrics[k] = np.where(gone, np.nan, np.asarray(metrics[k], dtype=float))
    data.update(metrics)
    df = pd.DataFrame(data)
    if trace_every:
        assert tr is not None, "a traced run returns its trace"
        df.attrs["trace"] = tr[0]
    return df


# summaries that are dataset columns as they are, in `axes.OUTPUTS` order
SUMMARY_COLUMNS = (
    "step_period_s",
    "knee_at_bsp_mean_rad",
    "knee_at_bsp_last_rad",
    "min_hip_height_m",
    "t_end_s",
    "settled",
)


def _kernel_inputs(
    warm: Warmup,
    cols: dict[str, np.ndarray],
    onset: np.ndarray,
    s: np.ndarray,
    cyc: Cycles,
    thresholds: Thresholds,
    early_exit: EarlyExit,
    friction: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The chunk's (param rows, experiment rows): the scenario's translation of its axis
    values, with the sweep's fixed inputs (the condition's step period, the recovery
    tolerance, the friction check) and, with early exit, each walker's cycle section."""
    fixed: dict = {
        "step_ref": cyc.step_s,
        "recover_tol": thresholds.recover_tol,
        "break_tol": thresholds.break_tol,
        "friction_check": float(friction),
    }
    if early_exit.eps > 0:
        fixed.update(
            scenario.early_exit_inputs(
                cols, onset, early_exit.eps, early_exit.strides, cyc.ref, cyc.inv, cyc.has_cycle
            )
        )
    return scenario.kernel_inputs(
        warm.reading,
        cols,
        onset,
        x_onset=s[:, HIP_X],
        v_steady=warm.speed,
        cpg_target=cyc.cpg,
        **fixed,
    )


def _axis_columns(cols: dict[str, np.ndarray], ids: np.ndarray) -> dict[str, object]:
    """The walker id and the axis columns of a chunk's rows (angles also over pi)."""
    data: dict[str, object] = {axes.WALKER_ID.name: ids.astype(np.int64)}
    for a in axes.dataset_axes(list(cols)):
        v = cols[a.name]
        data[a.column] = v.astype(object).astype(str) if a.is_text else v.astype(float)
        if a.over_pi_column:
            data[a.over_pi_column] = v.astype(float) / PI
    return data


def phase_shift(t_td: np.ndarray, ref: np.ndarray, period: float) -> np.ndarray:
    """The phase shift (cycles, in [-0.5, 0.5)) of leg A touchdowns at times `t_td` (s)
    against the unperturbed walker's touchdown times `ref` (s, sorted; stride `period` s):
    against the nearest reference touchdown, positive is a phase advance (the touchdown
    comes early). Meaningful for a walker back on the cycle."""
    t = np.asarray(t_td, dtype=float)
    k = np.clip(np.searchsorted(ref, t), 1, len(ref) - 1)
    near = np.where(np.abs(ref[k] - t) < np.abs(ref[k - 1] - t), ref[k], ref[k - 1])
    lag = (t - near) / period
    return np.floor(lag + 0.5) - lag


def _phase_shifts(d, rec, warm, backend, onset, horizon_s, thresholds, cols, cyc) -> np.ndarray:
    """`phase_shift` of every recovered walker against its own condition's walker: the
    reading's unperturbed walker where the condition is the reading's own, else the walker's
    twin (`conditions.twin_touchdowns`: its condition without the transients), over that
    condition's stride. NaN where not recovered or the condition has no cycle."""
    out = np.full(len(rec), np.nan)
    t_td = DiscView(d).t_td_a
    t_end = float(np.max(onset)) + horizon_s + warm.stride_s
    base = rec & (cyc.condition == 0)
    if np.any(base):
        ref = unperturbed_touchdowns(warm, backend, t_end, thresholds.h_fall_m)
        out[base] = phase_shift(t_td[base], ref, warm.stride_s)
    own = np.flatnonzero(rec & (cyc.condition != 0) & cyc.has_cycle)
    if len(own):
        sub = {k: np.asarray(v)[own] for k, v in cols.items()}
        refs = twin_touchdowns(warm, sub, t_end, backend, thresholds.h_fall_m, cyc.cpg[own])
        for i, ref in zip(own, refs, strict=True):
            if len(ref) >= 2 and ref[-1] >= t_td[i] - 2.0 * cyc.step_s[i]:  # the twin walked on
                out[i] = phase_shift(t_td[i : i + 1], ref, 2.0 * cyc.step_s[i])[0]
    return out


def _touchdowns(d: np.ndarray) -> np.ndarray:
    """Touchdowns of either leg so far (the kernel counts them in the discrete state)."""
    v = DiscView(d)
    return np.asarray(v.n_td_a + v.n_td_b, dtype=float)


# ---------------------------------------------------------------------------------------------
# Whole sweeps


@dataclass(frozen=True)
class ChunkTask:
    """One chunk's work, self-contained: its own rows of the walker table, never all of it."""

    chunk: int
    parts: list  # (Warmup, walker table slice, walker ids), one per model reading
    horizon_s: float
    thresholds: Thresholds
    out: str
    provenance: dict
    schema: pa.Schema
    spec: BackendSpec
    early_exit: EarlyExit = EarlyExit()
    friction: bool = False  # [settings] friction_check


def chunk_frame(task: ChunkTask, backend: Backend) -> pd.DataFrame:
    """One chunk's rows, sorted by walker id."""
    dfs = [
        run_chunk(
            w,
            table,
            np.arange(len(ids)),
            task.horizon_s,
            task.thresholds,
            backend,
            ids,
            task.early_exit,
            friction=task.friction,
        )
        for w, table, ids in task.parts
    ]
    return pd.concat(dfs).sort_values("walker_id", kind="stable").reset_index(drop=True)
