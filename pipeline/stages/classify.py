"""Outcome classification: pure predicates over per-walker summaries.

The kernel keeps summaries (see `kernels.equations.D_NAMES`), not trajectories. `summarize`
turns the final state and summaries into named metrics; the predicates below decide the
outcome from those metrics with thresholds from `Thresholds` (set in a sweep config's
``[classify]`` table). Each predicate works element-wise on arrays or on scalars.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from kernels import equations as eq
from kernels.layout import DiscView, StateView
from kernels.params import Params

OUTCOMES = ("walking", "fell_forward", "fell_backward", "stopped", "diverged")


@dataclass(frozen=True)
class Thresholds:
    """Classifier thresholds, all in SI units."""

    h_fall_m: float = 0.5  # hip below this height (m) is a fall (checked in the kernel)
    min_speed_mps: float = 0.2  # slower than this after the push is 'stopped'
    min_steps: int = 4  # fewer alternating steps after t_stat is 'stopped'
    recover_tol: float = 0.05  # step period within this fraction of the steady one
    recover_steps: int = 4  # ... for the last this many steps means 'recovered'
    break_tol: float = 0.3  # a step this far off the steady period is broken (steps_to_fall)

    @classmethod
    def from_dict(cls, d: dict) -> Thresholds:
        return cls(
            **{f.name: type(getattr(cls(), f.name))(d[f.name]) for f in fields(cls) if f.name in d}
        )


def summarize(
    states: np.ndarray, disc: np.ndarray, params: np.ndarray | Params
) -> dict[str, np.ndarray]:
    """Per-walker metrics (SI units) from final states (N, 44) and discrete states (N, ND).
    `params`: each walker's parameter rows (N, len(PARAM_NAMES)), as the kernel ran them, so
    that a walker's own leg lengths place its ankles; a `Params` holds for all of them."""
    d, sv = DiscView(disc), StateView(states)
    x1 = sv.hip_x
    rows = params.vector() if isinstance(params, Params) else np.asarray(params, dtype=float).T
    kin = eq.Kin(list(sv.q.T), [0.0] * 6, eq.ParamView(rows))  # ankle positions
    ankle_a, ankle_b = kin.xa, kin.xb
    t = d["t"]
    dur = np.maximum(t - d["t_stat_reached"], 1e-12)
    n_alt = d["n_alt"]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_step = np.where(n_alt > 0, d["step_sum"] / n_alt, np.nan)
        var = np.where(n_alt > 1, d["step_sumsq"] / n_alt - mean_step**2, np.nan)
        knee_mean = np.where(d["knee_n"] > 0, d["knee_sum"] / d["knee_n"], np.nan)
        stat_time = np.maximum(d["stat_time"], 1e-12)
    return {
        "t_end_s": t,
        "fallen": d["fallen"] > 0.5,
        "diverged": (d["diverged"] > 0.5) | ~np.isfinite(states).all(axis=1),
        "t_fall_s": np.where(d["fallen"] > 0.5, d["t_fall"], np.nan),
        "lean_m": x1 - 0.5 * (ankle_a + ankle_b),  # hip ahead of the feet: positive
        "hip_vx_mps": sv.hip_vx,
        "distance_m": x1 - d["x_start"],
        # NaN when the walker stopped (fell) before the steady part began
        "mean_speed_mps": np.where(d["stat_time"] > 0, (x1 - d["x_stat"]) / dur, np.nan),
        "n_steps": n_alt,
        "n_same_leg": d["n_same"],
        "step_period_s": mean_step,
        "step_period_cv": np.sqrt(np.maximum(var, 0.0)) / mean_step,
        "knee_at_bsp_mean_rad": knee_mean,
        "knee_at_bsp_last_rad": np.where(d["knee_n"] > 0, d["knee_last"], np.nan),
        "min_hip_height_m": d["hip_min"],
        "double_support_frac": d["ds_time"] / stat_time,
        "flight_frac": d["air_time"] / stat_time,
        "t_last_off_rhythm_s": d["t_last_bad"],
        "t_last_td_s": d["t_last_td"],
        "settled": d["settled"] > 0.5,
        "settle_distance": d["last_dist"],
        "friction_ratio_peak": d["friction_peak"],
        "slip_m": d["slip_m"],
        "slip_steps": d["slip_steps"],
        "rcof_peak": np.where(d["rcof_n"] > 0, d["rcof_peak"], np.nan),
        "rcof_above_frac": np.where(
            d["rcof_n"] > 0, d["rcof_above"] / np.maximum(d["rcof_n"], 1), np.nan
        ),
    }


# Pure predicates -------------------------------------------------------------------------


def is_diverged(m: dict, th: Thresholds) -> np.ndarray:
    return np.asarray(m["diverged"], dtype=bool)


def is_fallen(m: dict, th: Thresholds) -> np.ndarray:
    return np.asarray(m["fallen"], dtype=bool) & ~is_diverged(m, th)


def fell_forward(m: dict, th: Thresholds) -> np.ndarray:
    return is_fallen(m, th) & (np.asarray(m["lean_m"]) >= 0)


def fell_backward(m: dict, th: Thresholds) -> np.ndarray:
    return is_fallen(m, th) & (np.asarray(m["lean_m"]) < 0)


def is_stopped(m: dict, th: Thresholds) -> np.ndarray:
    slow = ~(np.asarray(m["mean_speed_mps"]) >= th.min_speed_mps)
    few = ~(np.asarray(m["n_steps"]) >= th.min_steps)
    return ~is_fallen(m, th) & ~is_diverged(m, th) & (slow | few)


def is_walking(m: dict, th: Thresholds) -> np.ndarray:
    return ~is_fallen(m, th) & ~is_diverged(m, th) & ~is_stopped(m, th)


def outcome(m: dict, th: Thresholds) -> np.ndarray:
    """One label of `OUTCOMES` per walker; exactly one predicate holds for each."""
    preds = [is_walking, fell_forward, fell_backward, is_stopped, is_diverged]
    masks = np.stack([np.atleast_1d(p(m, th)) for p in preds])
    assert (masks.sum(axis=0) == 1).all(), "outcome predicates must partition the walkers"
    return np.array(OUTCOMES, dtype=object)[masks.argmax(axis=0)]


def recovered(
    m: dict, onset_s: np.ndarray, step_ref_s: float | np.ndarray, th: Thresholds
) -> tuple:
    """(recovered?, recovery time after onset in s): the last off-rhythm step lies at least
    `recover_steps` steps (of `step_ref_s`, each walker's reference rhythm) before the end of
    the run, or the walker settled back on its limit cycle (early exit: it was retired
    because it had recovered)."""
    walking = is_walking(m, th)
    t_bad = np.asarray(m["t_last_off_rhythm_s"])
    settled = np.asarray(m.get("settled", False), dtype=bool)
    ok = walking & (settled | (t_bad < np.asarray(m["t_end_s"]) - th.recover_steps * step_ref_s))
    t_rec = np.where(ok, np.maximum(t_bad - onset_s, 0.0), np.nan)
    return ok, t_rec
