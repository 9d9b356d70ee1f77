"""Single walkers with a down-sampled trace: `flexwalk simulate` and the report's Fig. 3."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from kernels import batch
from kernels import equations as eq
from kernels.params import N_STATE, PI, Reading

from .classify import Thresholds, outcome, summarize


@dataclass(frozen=True)
class Push:
    force_N: float = 0.0
    onset_s: float | None = None  # absolute onset time (s)
    onset_phase: float | None = None  # or a phase of the steady gait cycle in [0, 1)
    duration_s: float = 0.5
    phi_m_rad: float = 0.05 * PI
    window_s: float = 2.0


def resolve_onset(
    reading: Reading, push: Push, backend, dt: float, warmup_s: float = 10.0
) -> float:
    """Onset time (s): given directly, or from a phase of the cycle after `warmup_s`."""
    if push.onset_s is not None:
        return float(push.onset_s)
    if push.onset_phase is None:
        return 1e9
    from .warmup import run_warmup

    w = run_warmup(reading, backend, dt, warmup_s, Thresholds().h_fall_m)
    return w.t_touchdown + push.onset_phase * w.stride_s


def simulate_one(
    reading: Reading,
    backend,
    *,
    t_end: float = 30.0,
    dt: float = 5e-4,
    push: Push = Push(),
    transient_s: float = 5.0,
    trace_dt: float = 0.005,
    thresholds: Thresholds | None = None,
    warmup_s: float = 10.0,
) -> tuple[dict, pd.DataFrame]:
    """Run one walker from the reading's start; returns (summary dict, trace DataFrame)."""
    thresholds = thresholds or Thresholds()
    onset = resolve_onset(reading, push, backend, dt, warmup_s)
    pushed = push.force_N != 0.0 or push.phi_m_rad != reading.params.phi_normal
    t_stat = (onset + push.duration_s if pushed and onset < t_end else 0.0) + transient_s
    s, d = batch.initial(reading, 1)
    e = batch.exp_rows(
        1,
        force=push.force_N,
        onset=onset,
        duration=push.duration_s,
        phi_m=push.phi_m_rad,
        window=push.window_s,
        t_stat=t_stat,
    )
    every = max(1, int(round(trace_dt / dt)))
    n_steps = int(round(t_end / dt))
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
    return summary, trace


def _f(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def trace_frame(tr: np.ndarray, reading: Reading) -> pd.DataFrame:
    """Trace samples (rows of state + discrete state) as a tidy DataFrame, SI units."""
    tr = tr[np.isfinite(tr[:, N_STATE + eq.D["t"]])]
    D = eq.D
    cols = {"t_s": tr[:, N_STATE + D["t"]]}
    for k, name in enumerate(["x1", "x2", "x3", "x4", "x5", "x6"]):
        cols[name] = tr[:, k]
        cols["d" + name] = tr[:, 6 + k]
    cols["knee_a_rad"] = tr[:, 2] - tr[:, 3]
    cols["knee_b_rad"] = tr[:, 4] - tr[:, 5]
    cols["contact_a"] = tr[:, N_STATE + D["contact_a"]] > 0.5
    cols["contact_b"] = tr[:, N_STATE + D["contact_b"]] > 0.5
    cols["t_td_a"] = tr[:, N_STATE + D["t_td_a"]]
    cols["t_td_b"] = tr[:, N_STATE + D["t_td_b"]]
    cols["latch_a"] = tr[:, N_STATE + D["latch_a"]]
    cols["latch_b"] = tr[:, N_STATE + D["latch_b"]]
    for i in range(16):
        cols[f"u{i + 1}"] = tr[:, 12 + i]
    return pd.DataFrame(cols)


def touchdowns(trace: pd.DataFrame, leg: str = "a") -> np.ndarray:
    """Debounced touchdown times (s) of one leg, read off the trace."""
    t = trace[f"t_td_{leg}"].to_numpy()
    return np.unique(t[t > 0])


def plot_walker(trace: pd.DataFrame, summary: dict, path: str, title: str = "") -> None:
    """Stick figure (like the seed's Fig. 3a) and knee angle with BSP marks (Fig. 3b)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 6.5), gridspec_kw={"height_ratios": [1.1, 1]})
    draw_sticks(ax1, trace, summary)
    ax1.set_title(title or f"{summary['model']}: {summary['outcome']}")
    draw_knee(ax2, trace, summary)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_sticks(ax, trace: pd.DataFrame, summary: dict, every_s: float = 0.1, l=(0.4, 0.5)) -> None:
    t = trace.t_s.to_numpy()
    idx = np.searchsorted(t, np.arange(t[0], t[-1], every_s))
    for i in idx:
        r = trace.iloc[i]
        hip = np.array([r.x1, r.x2])
        for th, sh, col in ((r.x3, r.x4, "tab:blue"), (r.x5, r.x6, "tab:orange")):
            knee = hip + l[0] * np.array([np.sin(th), -np.cos(th)])
            ank = knee + l[1] * np.array([np.sin(sh), -np.cos(sh)])
            ax.plot(*np.c_[hip, knee, ank], color=col, lw=0.6, alpha=0.8)
    on = (summary.get("push") or {}).get("onset_s")
    if on is not None and on <= t[-1]:
        x_on = float(np.interp(on, t, trace.x1))
        ax.axvline(x_on, color="k", lw=1.2)
    ax.axhline(0, color="0.3", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_knee(ax, trace: pd.DataFrame, summary: dict) -> None:
    t = trace.t_s.to_numpy()
    ax.plot(t, trace.knee_a_rad / PI, color="tab:blue", lw=1, label="knee A φ")
    tds = touchdowns(trace, "a")
    tds = tds[tds >= t[0]]
    if len(tds):
        ax.plot(
            tds, np.interp(tds, t, trace.knee_a_rad) / PI, "o", color="k", ms=3.5, label="φ at BSP"
        )
    push = summary.get("push") or {}
    on = push.get("onset_s")
    phi_n = summary.get("phi_normal_rad", 0.05 * PI)
    if on is not None:
        ax.axvspan(on, on + push["duration_s"], color="tab:red", alpha=0.15, label="push")
        tt = np.array([t[0], on, on, on + push["window_s"], on + push["window_s"], t[-1]])
        pm = push["phi_m_rad"]
        ax.plot(
            tt, np.array([phi_n, phi_n, pm, pm, phi_n, phi_n]) / PI, ":", color="k", label="φ_c"
        )
    else:
        ax.axhline(phi_n / PI, ls=":", color="k", label="φ_c")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("knee angle φ (π rad)")
    ax.legend(loc="upper right", fontsize=8, ncol=4)
