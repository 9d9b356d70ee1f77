"""What `flexwalk sensitivity` measures at each sample point, and the sweeps that measure it.

Outputs (one value a point; NaN where it is undefined, i.e. the point does not walk):

- the unperturbed gait: ``walks`` (1 if the unpushed walker walks the horizon), speed (m/s),
  step period (s), knee angle at BSP (rad);
- ``p_walk: <condition>``: P(walk) under each of the paper's four push conditions at one
  force near the default's f50, over the onset phases (the fixed-force sweep, OUT/dataset);
- ``f50: <condition>`` (N): the condition's 50 % survival force, from the adaptive boundary
  search (`pipeline.analysis.adaptive`) run on every walking point (OUT/search): tens of
  walkers a search instead of a dense grid's hundreds; 0 where the condition topples the
  unpushed walker at most phases (`f50`);
- ``rescue: forward`` = f50(forward, φ_m = 0) / f50(forward, unmodulated) and
  ``rescue: backward`` = f50(backward, φ_m = 0.08π) / f50(backward, unmodulated): the knee
  strategy's gain, dimensionless (the paper's forward figure is 150 N / 20 N = 7.5); NaN
  where the unmodulated f50 is 0;
- ``floquet_max``: the largest |Floquet multiplier| of the point's gait (`tools.cycle`,
  a few seconds a point; only when asked for).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.axes import AXES, FORCE, PHASE

# the paper's four conditions: (label, direction sign, phi_m / pi, default force N near the
# default reading's f50 on configs/survival.toml: 27, 110, 115, 136 N)
CONDITIONS = (
    ("forward, unmodulated", 1.0, 0.05, 28.0),
    ("forward, φ_m = 0", 1.0, 0.0, 110.0),
    ("backward, unmodulated", -1.0, 0.05, 115.0),
    ("backward, φ_m = 0.08π", -1.0, 0.08, 135.0),
)
# the knee strategy's gain per direction: (output, condition with it, condition without it)
RESCUES = (
    ("rescue: forward", CONDITIONS[1][0], CONDITIONS[0][0]),
    ("rescue: backward", CONDITIONS[3][0], CONDITIONS[2][0]),
)
MODEL = next(a for a in AXES if a.kind == "model")
PHI_M = next(a for a in AXES if a.strategy == "knee" and a.kind == "angle")  # and its window
GAIT = ("walks", "speed_mps", "step_period_s", "knee_at_bsp_rad")
P_WALK = tuple(f"p_walk: {c[0]}" for c in CONDITIONS)
F50 = tuple(f"f50: {c[0]}" for c in CONDITIONS)
SEARCHED = F50 + tuple(r[0] for r in RESCUES)
FLOQUET = "floquet_max"
OUTPUTS = GAIT + P_WALK + SEARCHED + (FLOQUET,)
DEFAULT_OUTPUTS = GAIT + P_WALK
WINDOW_S = 2.0  # s, the paper's modulation window


def _push_axes() -> dict:
    """The modulation window (s); the push lasts the axis default, the paper's 0.5 s."""
    return {str(PHI_M.lasts): [WINDOW_S]}


def fixed_sweep(name: str, src: str, settings: dict, models: list[str], forces, phases: int):
    """One sweep of every walking point: its unpushed walker, and each condition's push of
    `forces` (N, one per `CONDITIONS` row) at `phases` onset phases."""
    # deferred: loads the sweep config (pyarrow through the axis table)
    from pipeline.stages.config import config_from_dict

    grids: list[dict] = [{MODEL.name: models, FORCE: [0.0], PHASE: [0.0]}]
    for (_, sign, pm, _), f in zip(CONDITIONS, forces, strict=True):
        grids.append(
            {
                MODEL.name: models,
                FORCE: [sign * f],
                f"{PHI_M.name}_over_pi": [pm],
                PHASE: {"count": phases},
                **_push_axes(),
            }
        )
    st = {**settings, "fig3_traces": False}
    data = {"sweep": {"name": name, "sampling": "grid"}, "grids": grids, "settings": st}
    return config_from_dict(data, src)


def search_sweep(name: str, src: str, settings: dict, models: list[str], phases: int, search):
    """The adaptive boundary search of every walking point: the paper's three φ_m, both
    directions, `phases` onset phases, |F| up to `search["max_N"]` (N); `search` also holds
    the `[adaptive]` table's settings (target_halfwidth_N, ...)."""
    # deferred: loads the sweep config (pyarrow through the axis table)
    from pipeline.stages.config import config_from_dict

    search = dict(search)
    top = float(search.pop("max_N"))
    phi = sorted({c[2] for c in CONDITIONS})
    ax = {
        MODEL.name: models,
        FORCE: {"min": -top, "max": top},
        PHASE: {"count": phases},
        f"{PHI_M.name}_over_pi": phi,
        **_push_axes(),
    }
    st = {**settings, "fig3_traces": False}
    data = {
        "sweep": {"name": f"{name}-search", "sampling": "adaptive"},
        "axes": ax,
        "adaptive": search,
        "settings": st,
    }
    return config_from_dict(data, src)


def _points(df: pd.DataFrame, paths: list[Path]) -> pd.Series:
    return df[MODEL.column].map({str(p): i for i, p in enumerate(paths)})


def gait_and_p_walk(out: pd.DataFrame, df: pd.DataFrame, paths: list[Path], forces) -> None:
    """Fill `out`'s gait and P(walk) columns from the fixed-force sweep's rows `df`."""
    point = _points(df, paths)
    walking = df.outcome.astype(str) == "walking"
    gait = df[df[FORCE] == 0].assign(point=point).set_index("point")
    for i in gait.index:
        g = gait.loc[i]
        out.loc[i, "walks"] = float(g.outcome == "walking")
        if g.outcome == "walking":
            out.loc[i, list(GAIT[1:])] = [
                g.mean_speed_mps,
                g.step_period_s,
                g.knee_at_bsp_mean_rad,
            ]
    for (label, sign, pm, _), f in zip(CONDITIONS, forces, strict=True):
        sel = np.isclose(df[FORCE], sign * f) & np.isclose(df[PHI_M.column] / np.pi, pm)
        p = walking[sel].groupby(point[sel]).mean()
        out.loc[p.index, f"p_walk: {label}"] = p.to_numpy()


def f50_and_rescue(out: pd.DataFrame, df: pd.DataFrame, paths: list[Path]) -> None:
    """Fill `out`'s f50 (N) and rescue columns from the adaptive search's rows `df`: the
    survival fit per point and condition (onset phases pooled, `analysis.survival`)."""
    # deferred: loads the survival fits (statsmodels)
    from pipeline.analysis.survival import survival_estimates

    est = survival_estimates(df, [MODEL.column, PHI_M.column])
    est = est.assign(point=_points(est, paths))
    for label, sign, pm, _ in CONDITIONS:
        d = "forward" if sign > 0 else "backward"
        sel = (est.direction == d) & np.isclose(est[PHI_M.column] / np.pi, pm)
        e = est[sel]
        out.loc[e.point.to_numpy(), f"f50: {label}"] = [f50(r) for r in e.itertuples()]
    for name, with_, without in RESCUES:
        r = out[f"f50: {with_}"] / out[f"f50: {without}"]
        out[name] = r.where(np.isfinite(r))  # NaN where the unmodulated f50 is 0


def f50(fit) -> float:
    """A point's f50 (N) from its survival fit: the fit's f50, but 0 where P(walk) is below
    one half unpushed (a logistic f50 below 0, or every force fell: the condition alone
    topples the walker, so no push is survived); NaN where every force up to the search's
    top walked or the fit is flat (no f50 the search bounds)."""
    if fit.fit == "all_fall":
        return 0.0
    if fit.fit in ("logit", "separated"):
        return max(float(fit.f50_N), 0.0)
    return float("nan")


def floquet(out: pd.DataFrame, paths: list[Path], walks: np.ndarray, backend, dt: float) -> None:
    """Fill `out`'s largest |Floquet multiplier| per walking point (`tools.cycle`)."""
    # deferred: loads the limit-cycle tool (Taichi kernels)
    from kernels.params import load_reading
    from pipeline.stages.warmup import WarmupError
    from pipeline.tools.cycle import limit_cycle

    for i, (p, w) in enumerate(zip(paths, walks, strict=True)):
        if not w:
            continue
        try:
            res = limit_cycle(load_reading(str(p)), backend, dt=dt)
        except WarmupError:  # walks at the sweep's step, not at the cycle's: no orbit
            continue
        out.loc[i, FLOQUET] = res["max_abs_multiplier"]


__all__ = [
    "CONDITIONS",
    "DEFAULT_OUTPUTS",
    "FLOQUET",
    "OUTPUTS",
    "SEARCHED",
    "f50_and_rescue",
    "fixed_sweep",
    "floquet",
    "gait_and_p_walk",
    "search_sweep",
]
