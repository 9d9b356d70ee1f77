"""One walker from t = 0 with a down-sampled trace: the engine under `flexwalk simulate`,
`flexwalk replay --trace` and the sweep's Fig. 3 and boundary walkers."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd

from kernels import batch
from kernels.backend import Backend
from kernels.blocks.biped import BIPED
from kernels.layout import HIP_X, N_NEURON, NEVER_S, NX, Q_NAMES, PackedView
from kernels.params import PI, Reading
from pipeline import scenario
from pipeline.axes import POLICY, perturbation_axes, policy_of
from pipeline.stages.classify import Thresholds, outcome, summarize
from pipeline.stages.conditions import walker_cycles
from pipeline.stages.config import Settings
from pipeline.stages.warmup import run_warmup

DT_S = Settings().dt_s  # s
WARMUP_S = Settings().warmup_s  # s


def _scalar(v: np.ndarray) -> Any:
    x = v[0]
    return str(x) if isinstance(x, str) else float(x)


def simulate_one(
    reading: Reading,
    backend: Backend,
    *,
    t_end: float = 30.0,
    dt: float = DT_S,
    values: Mapping[str, Any] | None = None,
    onset_s: float | None = None,
    transient_s: float = 5.0,
    trace_dt: float = 0.005,
    thresholds: Thresholds | None = None,
    warmup_s: float = WARMUP_S,
    full_trace: bool = True,
) -> tuple[dict, pd.DataFrame]:
    """Run one walker from the reading's start (t = 0); returns (summary dict, trace).

    The walker is a row of axis values (`values`: any axis of `pipeline.axes`, by name,
    ``params.<name>`` included; every other axis at its default, except phi_m, which
    defaults to the reading's own phi_c), turned into kernel inputs by `pipeline.scenario`
    as in a sweep. Its perturbation begins at `onset_s` (s), or, with ``onset_phase`` among
    `values`, at that phase of the steady cycle after a `warmup_s` warm-up: at the very
    warm-up snapshot a sweep starts that walker from, so that both runs are bitwise one.

    Gait statistics start `transient_s` after the start (or after the push); a run too short
    for that uses its second half after the push instead, and says so in ``note``. Without
    `full_trace` the trace is thinned to at most `COARSE_SAMPLES` samples (it then only
    serves the summary's hip heights); a full one larger than `MAX_TRACE_BYTES` is refused
    with ValueError before anything runs."""
    thresholds = thresholds or Thresholds()
    given = dict(values or {})
    given.setdefault("phi_m", reading.params.phi_normal)
    phase = given.pop("onset_phase", None)
    cols = scenario.walker_columns(given, 1)
    n_steps = int(round(t_end / dt))
    every = _trace_every(n_steps, dt, t_end, trace_dt, full_trace)
    cache: dict = {}

    def warm():  # the warm-up, run at most once (for the onset phase and for v_ref)
        if "w" not in cache:
            cache["w"] = run_warmup(reading, backend, dt, warmup_s, thresholds.h_fall_m)
        return cache["w"]

    onset, x_onset = _onset(cols, onset_s, phase, warm)
    commands = policy_of({POLICY.column: cols[POLICY.name][0]}).commands
    v_steady = warm().speed if commands and cols["v_ref_mps"][0] <= 0 else 0.0
    kinds = any(scenario.perturbed(cols, a.name)[0] for a in perturbation_axes())
    pushed = kinds or commands or cols["phi_m"][0] != reading.params.phi_normal
    base = onset + cols["push_duration_s"][0] if pushed and onset < t_end else 0.0
    t_stat, thresholds, note = _stats_window(base, t_end, transient_s, thresholds, pushed)
    on, ts = np.array([onset]), np.array([t_stat])
    s, d = batch.initial(reading, 1)
    k_on = min(int(round(onset / dt)), n_steps) if onset < t_end else 0
    parts = []
    if k_on > 0:
        # up to onset the walker is the reading's own unperturbed one, as in a sweep's
        # warm-up (its parameters, its controller state, no terrain); from onset on its axes
        # act (the terrain placed under the hip there), the run continued bit for bit
        own = scenario.walker_columns({"phi_m": cols["phi_m"]}, 1)
        p0, e0 = scenario.kernel_inputs(reading, own, on, t_stat=ts)
        s, d, tr0 = _traced(reading, backend, s, p0, e0, d, k_on, dt, thresholds, every)
        parts.append(tr0)
        x_onset = s[:, HIP_X] if x_onset is None else x_onset
    p, e = scenario.kernel_inputs(  # the CPG reset's target: its condition's cycle's
        reading,
        cols,
        on,
        x_onset=x_onset,
        v_steady=v_steady,
        t_stat=ts,
        cpg_target=lambda: walker_cycles(warm(), cols, t_end, backend, thresholds.h_fall_m).cpg,
    )
    s1, d1, tr = _traced(reading, backend, s, p, e, d, n_steps - k_on, dt, thresholds, every)
    parts.append(tr)
    trace = trace_frame(np.concatenate(parts), reading)
    summary = _summary(reading, summarize(s1, d1, p), thresholds, trace, t_stat, dt)
    summary["push"] = scenario.push_summary(cols, onset)
    summary["axes"] = {name: _scalar(v) for name, v in cols.items()}
    if note:
        summary["note"] = note
    return summary, trace


def _onset(cols: dict, onset_s: float | None, phase, warm) -> tuple[float, np.ndarray | None]:
    """The walker's onset (s) and, from an onset phase, its hip x there (m): at `onset_s`,
    at that phase of the warm-up's steady cycle (`cols` gets the phase), or never."""
    if onset_s is not None:
        return float(onset_s), None
    if phase is not None:
        cols["onset_phase"] = np.array([float(phase)])
        snap, _, t_snap = warm().snapshot(cols["onset_phase"])
        return float(t_snap[0]), snap[:, HIP_X]
    return NEVER_S, None


def _traced(reading, backend, s, p, e, d, n_steps, dt, thresholds, every):
    """`n_steps` of one walker, traced every `every` steps: (state, discrete, trace rows)."""
    s, d, tr = backend.simulate(
        reading, s, p, e, d, n_steps, dt, h_fall=thresholds.h_fall_m, trace_every=every, n_trace=1
    )
    assert tr is not None, "a traced run returns its trace"
    return s, d, tr[0]


def _trace_every(n_steps: int, dt: float, t_end: float, trace_dt: float, full: bool) -> int:
    """Steps between trace samples; a full trace over `MAX_TRACE_BYTES` is a ValueError."""
    every = max(1, int(round(trace_dt / dt)))
    if not full:
        return max(every, -(-n_steps // COARSE_SAMPLES))
    need = -(-n_steps // every) * NX * 8 * 3  # the kernel's rows, the frame, a copy
    if need > MAX_TRACE_BYTES:
        raise ValueError(
            f"a trace of {t_end:g} s every {trace_dt:g} s needs about "
            f"{need / 2**30:.1f} GiB (limit {MAX_TRACE_BYTES / 2**30:.0f} "
            "GiB); shorten --t-end"
        )
    return every


def _stats_window(
    base: float, t_end: float, transient_s: float, th: Thresholds, pushed: bool
) -> tuple[float, Thresholds, str | None]:
    """(t_stat in s, thresholds, note): gait statistics from `transient_s` after `base`, or
    over the second half of a run too short for that (with fewer steps needed, said)."""
    t_stat = base + transient_s
    if t_stat <= base + 0.5 * (t_end - base):
        return t_stat, th, None
    t_stat = base + 0.5 * (t_end - base)
    k = max(1, min(th.min_steps, int((t_end - t_stat) / 0.5)))
    note = (
        f"a short run: gait statistics over {t_stat:.2f}-{t_end:g} s (normally from "
        f"{transient_s:g} s after the {'push' if pushed else 'start'})"
        + (
            f", walking needs {k} alternating step(s) there instead of {th.min_steps}"
            if k < th.min_steps
            else ""
        )
    )
    return t_stat, replace(th, min_steps=k), note


def _summary(
    reading: Reading, m: dict, th: Thresholds, trace: pd.DataFrame, t_stat: float, dt: float
) -> dict:
    """The gait summary `flexwalk simulate --json` prints (SI units)."""
    steady = trace[trace.t_s >= t_stat]
    step = float(m["step_period_s"][0])
    speed = float(m["mean_speed_mps"][0])
    ds, air = float(m["double_support_frac"][0]), float(m["flight_frac"][0])
    return {
        "model": reading.name,
        "outcome": str(outcome(m, th)[0]),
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
        "hip_height_min_m": _f(steady[BIPED.hip_y].min()) if len(steady) else None,
        "hip_height_max_m": _f(steady[BIPED.hip_y].max()) if len(steady) else None,
        "distance_m": _f(m["distance_m"][0]),
        "slip_m": _f(m["slip_m"][0]),
        "slip_per_step_m": _f(m["slip_m"][0] / max(int(m["n_steps"][0]), 1)),
        "slip_steps": int(m["slip_steps"][0]),
        "rcof_peak": _f(m["rcof_peak"][0]),
        "rcof_above_frac": _f(m["rcof_above_frac"][0]),
        "steady_from_s": t_stat,
        "dt_s": dt,
    }


COARSE_SAMPLES = 20_000  # trace samples kept when no trace is written
MAX_TRACE_BYTES = 2 * 2**30  # B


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
    for leg in (g.key for g in BIPED.legs):
        cols[f"knee_{leg}_rad"] = s.knee(leg)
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
