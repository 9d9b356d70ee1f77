"""Single walkers with a down-sampled trace: `flexwalk simulate` and the sweep's Fig. 3 walkers."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from kernels import batch
from kernels.backend import Backend
from kernels.layout import N_NEURON, NX, Q_NAMES, PackedView
from kernels.params import PI, Reading

from .axes import DEFAULTS
from .classify import Thresholds, outcome, summarize
from .config import Settings

DT_S = Settings().dt_s  # s
WARMUP_S = Settings().warmup_s  # s


@dataclass(frozen=True)
class Push:
    """One walker's push and modulation; defaults from the axis table (`pipeline.axes`)."""

    force_N: float = DEFAULTS["force_N"]  # N, forward positive
    onset_s: float | None = None  # absolute onset time (s)
    onset_phase: float | None = None  # or a phase of the steady gait cycle in [0, 1)
    duration_s: float = DEFAULTS["push_duration_s"]  # s
    phi_m_rad: float = DEFAULTS["phi_m"]  # rad
    window_s: float = DEFAULTS["window_s"]  # s
    phi_c_policy: str = "window"  # or "speed": phi_c from the hip speed at each BSP
    speed_gain: float = DEFAULTS["speed_gain"]  # rad per m/s
    speed_gain_slow: float = DEFAULTS["speed_gain_slow"]  # rad per m/s below v_ref; NaN: same
    speed_tau_s: float = DEFAULTS["speed_tau_s"]  # s; 0: the last step's mean speed
    v_ref_mps: float = 0.0  # m/s; 0: the steady gait's (from a warm-up)
    phi_c_min: float = DEFAULTS["phi_c_min"]  # rad
    phi_c_max: float = DEFAULTS["phi_c_max"]  # rad


def resolve_onset(
    reading: Reading, push: Push, backend: Backend, dt: float, warmup_s: float = WARMUP_S,
    warm=None,
) -> float:  # fmt: skip
    """Onset time (s): given directly, or from a phase of the cycle after `warmup_s`
    (`warm`: a callable giving that warm-up, so that a caller runs it once)."""
    if push.onset_s is not None:
        return float(push.onset_s)
    if push.onset_phase is None:
        return 1e9
    if warm is None:
        from .warmup import run_warmup

        w = run_warmup(reading, backend, dt, warmup_s, Thresholds().h_fall_m)
    else:
        w = warm()
    return w.t_touchdown + push.onset_phase * w.stride_s


def simulate_one(
    reading: Reading,
    backend: Backend,
    *,
    t_end: float = 30.0,
    dt: float = DT_S,
    push: Push = Push(),
    transient_s: float = 5.0,
    trace_dt: float = 0.005,
    thresholds: Thresholds | None = None,
    warmup_s: float = WARMUP_S,
    full_trace: bool = True,
) -> tuple[dict, pd.DataFrame]:
    """Run one walker from the reading's start; returns (summary dict, trace DataFrame).

    Gait statistics start `transient_s` after the start (or after the push); a run too short
    for that uses its second half after the push instead, and says so in ``note``. Without
    `full_trace` the trace is thinned to at most `COARSE_SAMPLES` samples (it then only
    serves the summary's hip heights); a full one larger than `MAX_TRACE_BYTES` is refused
    with ValueError before anything runs."""
    thresholds = thresholds or Thresholds()
    if math.isnan(push.speed_gain_slow):  # unset: the symmetric gain
        push = replace(push, speed_gain_slow=push.speed_gain)
    n_steps = int(round(t_end / dt))
    every = max(1, int(round(trace_dt / dt)))
    if full_trace:
        need = -(-n_steps // every) * NX * 8 * 3  # the kernel's rows, the frame, a copy
        if need > MAX_TRACE_BYTES:
            raise ValueError(f"a trace of {t_end:g} s every {trace_dt:g} s needs about "
                             f"{need / 2**30:.1f} GiB (limit {MAX_TRACE_BYTES / 2**30:.0f} "
                             "GiB); shorten --t-end")  # fmt: skip
    else:
        every = max(every, -(-n_steps // COARSE_SAMPLES))
    cache: dict = {}

    def warm():  # the warm-up, run at most once (for the onset phase and for v_ref)
        if "w" not in cache:
            from .warmup import run_warmup

            cache["w"] = run_warmup(reading, backend, dt, warmup_s, thresholds.h_fall_m)
        return cache["w"]

    onset = resolve_onset(reading, push, backend, dt, warmup_s, warm)
    pushed = push.force_N != 0.0 or push.phi_m_rad != reading.params.phi_normal
    base = onset + push.duration_s if pushed and onset < t_end else 0.0
    t_stat = base + transient_s
    note = None
    if t_stat > base + 0.5 * (t_end - base):
        t_stat = base + 0.5 * (t_end - base)
        k = max(1, min(thresholds.min_steps, int((t_end - t_stat) / 0.5)))
        note = (f"a short run: gait statistics over {t_stat:.2f}-{t_end:g} s (normally from "
                f"{transient_s:g} s after the {'push' if pushed else 'start'})"
                + (f", walking needs {k} alternating step(s) there instead of "
                   f"{thresholds.min_steps}" if k < thresholds.min_steps else ""))  # fmt: skip
        thresholds = replace(thresholds, min_steps=k)
    s, d = batch.initial(reading, 1)
    policy = {}
    if push.phi_c_policy == "speed":
        v_ref = push.v_ref_mps
        if v_ref <= 0:
            v_ref = warm().speed
        policy = {"policy": 1.0, "speed_gain": push.speed_gain,
                  "speed_gain_slow": push.speed_gain_slow,
                  "speed_tau": push.speed_tau_s,
                  "v_ref": v_ref,
                  "phi_c_min": push.phi_c_min, "phi_c_max": push.phi_c_max}  # fmt: skip
    e = batch.exp_rows(
        1,
        force=push.force_N,
        onset=onset,
        duration=push.duration_s,
        phi_m=push.phi_m_rad,
        window=push.window_s,
        t_stat=t_stat,
        **policy,
    )
    s1, d1, tr = backend.simulate(
        reading, s, batch.param_rows(reading, 1), e, d, n_steps, dt,
        h_fall=thresholds.h_fall_m, trace_every=every, n_trace=1,
    )  # fmt: skip
    m = summarize(s1, d1, reading.params)
    trace = trace_frame(tr[0], reading)
    steady = trace[trace.t_s >= t_stat]
    step = float(m["step_period_s"][0])
    speed = float(m["mean_speed_mps"][0])
    ds, air = float(m["double_support_frac"][0]), float(m["flight_frac"][0])
    summary = {
        "model": reading.name,
        "outcome": str(outcome(m, thresholds)[0]),
        "t_fall_s": _f(m["t_fall_s"][0]),
        "t_end_s": float(m["t_end_s"][0]),
        "mean_speed_mps": _f(speed),
        "step_period_s": _f(step),
        "step_period_cv": _f(m["step_period_cv"][0]),
        "stride_period_s": _f(2 * step),
        "stride_length_m": _f(2 * step * speed),
        "duty_factor": _f((1.0 + ds - air) / 2.0),
        "double_support_frac": _f(ds),
        "n_steps": int(m["n_steps"][0]),
        "n_same_leg_steps": int(m["n_same_leg"][0]),
        "knee_angle_at_bsp_rad": _f(m["knee_at_bsp_mean_rad"][0]),
        "knee_angle_at_bsp_over_pi": _f(m["knee_at_bsp_mean_rad"][0] / PI),
        "phi_normal_rad": reading.params.phi_normal,
        "hip_height_min_m": _f(steady.x2.min()) if len(steady) else None,
        "hip_height_max_m": _f(steady.x2.max()) if len(steady) else None,
        "distance_m": _f(m["distance_m"][0]),
        "push": {**push.__dict__, "onset_s": onset if onset < 1e8 else None},
        "steady_from_s": t_stat,
        "dt_s": dt,
    }
    if note:
        summary["note"] = note
    return summary, trace


COARSE_SAMPLES = 20_000  # trace samples kept when no trace is written
MAX_TRACE_BYTES = 2 * 2**30  # B


def write_trace(trace: pd.DataFrame, summary: dict, path) -> None:
    """The trace as Parquet, with the run's summary (model, push, dt) as provenance in the
    schema metadata under b"flexwalk" (columns: docs/SCHEMA.md, "Traces")."""
    import json

    import pyarrow as pa
    import pyarrow.parquet as pq

    from . import __version__

    table = pa.Table.from_pandas(trace, preserve_index=False)
    prov = {"flexwalk_version": __version__, "summary": summary}
    meta = {**(table.schema.metadata or {}), b"flexwalk": json.dumps(prov, default=str).encode()}
    pq.write_table(table.replace_schema_metadata(meta), path)


def _f(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def trace_frame(tr: np.ndarray, reading: Reading) -> pd.DataFrame:
    """Trace samples (packed rows of state + discrete state) as a tidy DataFrame, SI units.

    Columns: t_s; x1..x6 and their rates dx1..dx6; knee_a_rad, knee_b_rad; contact_a/b;
    t_td_a/b (last touchdown, s); latch_a/b; u1..u16 (docs/SCHEMA.md, "Traces")."""
    v = PackedView(tr[np.isfinite(PackedView(tr).t)])
    s = v.s
    cols = {"t_s": v.t}
    for name in Q_NAMES:
        cols[name] = s[name]
        cols["d" + name] = s["d" + name]
    cols["knee_a_rad"] = s.knee_a
    cols["knee_b_rad"] = s.knee_b
    for leg in "ab":
        cols[f"contact_{leg}"] = v[f"contact_{leg}"] > 0.5
    for slot in ("t_td", "latch"):
        for leg in "ab":
            cols[f"{slot}_{leg}"] = v[f"{slot}_{leg}"]
    cols["v_step_mps"] = v.v_step  # the last step's hip speed (speed policy's input)
    cols["v_filt_mps"] = v.v_filt  # the low-passed hip speed (its input when speed_tau > 0)
    cols["phi_cmd_rad"] = np.where(v.cmd_set > 0.5, v.phi_cmd, np.nan)  # its phi_c
    for i in range(1, N_NEURON + 1):
        cols[f"u{i}"] = s[f"u{i}"]
    return pd.DataFrame(cols)
