"""The one scenario: a walker's row of the walker table turned into kernel inputs.

Every tool that runs walkers (`flexwalk sweep`, `simulate`, `replay`, `neutral`,
`calibrate`, the Fig. 3 walkers) describes them the same way, as values of the axes of
`pipeline.axes` (any axis, ``params.<name>`` included), and this module is the only place
where those values become kernel inputs:

- `walker_columns`: every axis a column (an axis the caller leaves out holds its default),
  and the "follows another axis" rule (`Axis.follows`: an unset slow-side gain is the gain);
- `kernel_inputs`: the parameter rows (``params.*`` axes override the reading's values) and
  the experiment rows (each axis's `Axis.exp` input, and `derived_inputs`, the only place
  where axes combine);
- `early_exit_inputs`: when a walker may be retired as back on the limit cycle, from the
  axes' `lasts` and `waits` fields (a perturbation that outlasts the horizon never settles).

The tools differ only in where a walker starts (a warm-up snapshot at its onset phase, or
t = 0 with an absolute onset) and in what they measure.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np

from kernels import batch
from kernels.layout import (
    CPG_COORDS,
    FAR_M,
    HELD_S,
    NEVER_S,
    REST_OF_RUN_S,
    SETTLE_COORDS,
    SETTLE_DISC,
    is_held,
)
from kernels.params import PARAM_INDEX, Reading, weight_pattern, weight_vector
from pipeline.axes import AXES, AXIS, POLICY, dataset_axes, get_axis, is_dynamic


class Snapshots(Protocol):
    """What a sweep walker starts from (`pipeline.stages.warmup.Warmup`, which itself runs the
    unperturbed walker through this module)."""

    def snapshot(self, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


__all__ = [
    "FAR_M",
    "HELD_S",
    "NEVER_S",
    "REST_OF_RUN_S",
    "derived_inputs",
    "aperiodic",
    "drifting",
    "early_exit_inputs",
    "is_held",
    "kernel_inputs",
    "perturbed",
    "own_values",
    "persistent",
    "push_summary",
    "resolve_follows",
    "start",
    "walker_columns",
]


def resolve_follows(cols: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """`cols` with each unset (NaN) value of an axis that `follows` another replaced by that
    axis's value (a walker's unset slow-side gain is its own `speed_gain`)."""
    out = dict(cols)
    for a in AXES:
        if a.follows and a.name in out:
            v = np.asarray(out[a.name], dtype=float)
            other = np.asarray(out.get(a.follows, AXIS[a.follows].default), dtype=float)
            out[a.name] = np.where(np.isnan(v), other, v)
    return out


def start(warm: Snapshots, cols: Mapping[str, np.ndarray]) -> tuple:
    """(states, discrete states, onset times in s) of a sweep's walkers: each from the
    warm-up snapshot at its onset phase, where its perturbation begins."""
    return warm.snapshot(np.asarray(cols["onset_phase"], dtype=float))


def walker_columns(values: Mapping[str, Any], n: int) -> dict[str, np.ndarray]:
    """One array of length `n` per axis: the given values (scalars are broadcast), every
    other axis at its default, the follow rule applied. Raises KeyError on an unknown axis."""
    cols: dict[str, np.ndarray] = {}
    for name, v in values.items():
        a = get_axis(name)
        arr = np.asarray(v, dtype=object if a.is_text else float)
        if arr.ndim and arr.shape != (n,):
            raise ValueError(f"{name}: {arr.shape[0]} values for {n} walkers")
        cols[name] = np.full(n, arr.item(), dtype=arr.dtype) if arr.ndim == 0 else arr
    for a in AXES:  # an axis the caller's table lacks holds its neutral default
        if a.name not in cols:
            cols[a.name] = np.full(n, a.default, dtype=object if a.is_text else float)
    return resolve_follows(cols)


def derived_inputs(
    cols: Mapping[str, np.ndarray], x_onset: np.ndarray | None, v_steady: float = 0.0
) -> dict[str, np.ndarray]:
    """Kernel inputs that combine axes (the only place axes combine): the ankle torque
    factors of each leg from `ankle_scale` and `ankle_side`; the terrain and the slippery
    patch, placed from the
    hip's position at onset `x_onset` (m; None: not known yet, the terrain is kept far
    away, which only a run that stops before onset may use); and the policy with its
    reference speed (`v_ref_mps` = 0: the steady gait's `v_steady`, m/s)."""
    scale = np.asarray(cols["ankle_scale"], dtype=float)
    side = np.asarray(cols["ankle_side"]).astype(str)
    one = np.ones_like(scale)
    slope = np.asarray(cols["slope_rad"], dtype=float)
    h = np.asarray(cols["step_height_m"], dtype=float)
    far = np.full_like(scale, FAR_M)  # m: no ramp, no step
    x0 = far if x_onset is None else np.asarray(x_onset, dtype=float)
    v_ref = np.asarray(cols["v_ref_mps"], dtype=float)
    choices = list(POLICY.choices)  # a policy's kernel code is its index among them
    policy = np.array([choices.index(str(c)) for c in cols[POLICY.name]], dtype=float)
    step_at = x0 + np.asarray(cols["step_distance_m"], dtype=float)
    rough = np.asarray(cols["terrain_sigma_m"], dtype=float) != 0
    rough_at = x0 + np.asarray(cols["terrain_distance_m"], dtype=float)
    patch = np.asarray(cols["patch_length_m"], dtype=float)
    return {
        "patch_mu": np.where(patch > 0, np.asarray(cols["patch_mu"], dtype=float), np.inf),
        "patch_x": np.where(patch > 0, x0, far),
        "patch_end": np.where(patch > 0, x0 + patch, far),
        "policy": policy,
        "v_ref": np.where(v_ref > 0, v_ref, v_steady),
        "ankle_a": np.where(np.isin(side, ("A", "both")), scale, one),
        "ankle_b": np.where(np.isin(side, ("B", "both")), scale, one),
        "slope_x": np.where(slope != 0, x0, far),
        "slope_sin": np.sin(slope),
        "slope_cos": np.cos(slope),
        "step_h": h,
        "step_x": np.where(h != 0, step_at, far),
        "rough_x": np.where(rough, rough_at, far),
    }


def kernel_inputs(
    reading: Reading,
    cols: Mapping[str, np.ndarray],
    onset: np.ndarray,
    *,
    x_onset: np.ndarray | None = None,
    v_steady: float = 0.0,
    t_stat: np.ndarray | None = None,
    cpg_target: np.ndarray | Callable[[], np.ndarray] | None = None,
    **fixed: float | np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(parameter rows, experiment rows) of walkers `cols` (from `walker_columns`) whose
    perturbation and window begin at `onset` (s). Summaries of the steady part start at
    `t_stat` (s; default: when the push ends). `cpg_target`: the CPG's state on the limit
    cycle at leg A's touchdown (`kernels.layout.CPG_COORDS`): one for all walkers
    (`Warmup.cpg_target`) or one a walker (`conditions.Cycles.cpg`, its condition's), or a
    function that returns it (called only if needed), which a walker with cpg_reset > 0
    needs. `fixed`: further experiment inputs by their
    `kernels.layout.EXP_NAMES` name (step_ref, recover_tol, the early exit's)."""
    onset = np.asarray(onset, dtype=float)
    n = len(onset)
    table = dataset_axes(list(cols))
    exp: dict[str, Any] = {a.exp: np.asarray(cols[a.name], float) for a in table if a.exp}
    exp.update(derived_inputs(cols, x_onset, v_steady))
    exp["onset"] = onset
    exp["t_stat"] = onset + exp["duration"] if t_stat is None else t_stat
    if np.any(np.asarray(cols["cpg_reset"], dtype=float) != 0):
        if cpg_target is None:
            raise ValueError("cpg_reset: this tool has no limit cycle to reset the CPG to")
        target = np.asarray(cpg_target() if callable(cpg_target) else cpg_target, dtype=float)
        target = np.broadcast_to(target, (n, len(CPG_COORDS)))  # one target, or one a walker
        exp.update({f"reset_{c}": target[:, k] for k, c in enumerate(CPG_COORDS)})
    exp.update(fixed)
    e = batch.exp_rows(n, **exp)
    p = batch.param_rows(reading, n)
    for a in table:
        if a.param:
            p[:, PARAM_INDEX[a.param]] = np.asarray(cols[a.name], dtype=float)
    swept = [a for a in table if a.weight]
    if swept:  # each walker's weights after its parameters (`taichi_backend` reads them)
        pattern = weight_pattern(reading.weights)
        w = np.tile(weight_vector(reading.weights, pattern), (n, 1))
        for a in swept:
            w[:, pattern.index(a.weight)] = np.asarray(cols[a.name], dtype=float)
        p = np.concatenate([p, w], axis=1)
    return p, e


def row_values(row: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """A walker's axis values, by axis name, from its dataset row (one element each): what
    `replay` and the sweep's boundary traces run it from."""
    names = [c for c in row.keys() if is_dynamic(c)]
    out = {}
    for a in dataset_axes(names):
        v = row[a.column]
        out[a.name] = np.array([str(v)], dtype=object) if a.is_text else np.array([float(v)])
    return out


def push_summary(cols: Mapping[str, np.ndarray], onset: float) -> dict:
    """The first walker's push and controller, as the figures read them (SI units)."""
    return {
        "onset_s": onset if onset < HELD_S else None,
        "force_N": float(cols["force_N"][0]),
        "duration_s": float(cols["push_duration_s"][0]),
        "phi_m_rad": float(cols["phi_m"][0]),
        "window_s": float(cols["window_s"][0]),
        "phi_c_policy": str(cols["phi_c_policy"][0]),
    }


def perturbed(cols: Mapping[str, np.ndarray], name: str) -> np.ndarray:
    """Walkers whose perturbation axis `name` is away from its neutral default."""
    return np.asarray(cols[name], dtype=float) != AXIS[name].default


def persistent(cols: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each walker's *condition*: what still acts on it once its transients are over. An axis
    that `lasts` a duration that ends (a push, the phi_m window, an ankle change of so many
    seconds), and that duration, are back at their defaults; one held for the rest of the
    run (`is_held`: a duration of `HELD_S` or more) is kept; a perturbation the walker
    passes (`Axis.passes`: a slippery patch) is back at its default; the onset phase is the start,
    not the condition. Every other axis (sustained kinds, ramps, steps, the controller,
    ``params.*``, ``weights.*``) is kept as it is. (A duration that ends after the horizon is
    not a condition: the walker never gets past it, and never settles.)"""
    out = {k: np.array(v, copy=True) for k, v in cols.items()}
    for a in AXES:
        if a.sampling_unit and not a.perturbation and a.name in out:
            out[a.name] = np.full_like(out[a.name], a.default)
    for a in AXES:
        if a.passes and a.name in out:  # left behind: the ground it walks on is the reading's
            out[a.name] = np.full_like(out[a.name], a.default)
    for a in AXES:
        if a.lasts is None or a.name not in out:
            continue
        held = is_held(cols[a.lasts])
        out[a.name] = np.where(held, out[a.name], a.default)
        out[a.lasts] = np.where(held, REST_OF_RUN_S, AXIS[a.lasts].default)
    return out


def own_values(reading: Reading, names: list[str]) -> dict[str, np.ndarray]:
    """The reading's own value of each ``params.*`` and ``weights.*`` axis in `names` (one
    element each): the unperturbed walker of a table that sweeps them."""
    out: dict[str, np.ndarray] = {}
    for a in dataset_axes([n for n in names if is_dynamic(n)]):
        if a.param:
            out[a.name] = np.array([float(getattr(reading.params, a.param))])
        elif a.weight:
            pattern = weight_pattern(reading.weights)
            w = weight_vector(reading.weights, pattern)[pattern.index(a.weight)]
            out[a.name] = np.array([float(w)])
    return out


def aperiodic(cols: Mapping[str, np.ndarray]) -> np.ndarray:
    """Walkers under a perturbation that has no limit cycle (`Axis.periodic` False)."""
    out = np.zeros(len(next(iter(cols.values()))), dtype=bool)
    for a in AXES:
        if not a.periodic and a.name in cols:
            out |= perturbed(cols, a.name)
    return out


def drifting(cols: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per settle coordinate that some perturbation makes non-periodic (`Axis.drifts`), the
    walkers it drifts for (the hip height on a ramp)."""
    out: dict[str, np.ndarray] = {}
    for a in AXES:
        for c in a.drifts:
            on = perturbed(cols, a.name)
            out[c] = out[c] | on if c in out else on
    return out


PASS_SPEED_MPS = 0.5  # m/s: early exit waits as if a walker crossed a patch this slowly


def early_exit_inputs(
    cols: Mapping[str, np.ndarray],
    onset: np.ndarray,
    eps: float,
    strides: int,
    ref: np.ndarray,
    inv: np.ndarray,
    has_cycle: np.ndarray,
) -> dict[str, Any]:
    """The early exit's experiment inputs: compare leg A touchdowns with each walker's limit
    cycle on its section (`ref`, `inv`: (n, coordinates) state and 1 / scale of
    `SETTLE_COORDS` + `SETTLE_DISC`; `pipeline.stages.conditions`) once every window after onset
    (`Axis.waits`) and every perturbation that ends (`Axis.lasts`) is over, and a stretch of
    ground the walker passes (`Axis.passes`) is behind it at `PASS_SPEED_MPS`; one held for the
    rest of the run is the walker's condition (`persistent`). A walker without
    a cycle (`has_cycle` False: rough ground, a condition that does not settle) never
    settles (eps 0)."""
    onset = np.asarray(onset, dtype=float)
    end = np.zeros_like(onset)
    for a in AXES:
        if a.waits:
            dur = np.asarray(cols[a.name], dtype=float)
            end = np.maximum(end, np.where(is_held(dur), 0.0, dur))
        if a.passes:  # a stretch of ground (m): wait while a walker at 0.5 m/s crosses it
            end = np.maximum(end, np.asarray(cols[a.name], dtype=float) / PASS_SPEED_MPS)
        if a.perturbation and a.lasts is not None:
            dur = np.asarray(cols[a.lasts], dtype=float)
            on = perturbed(cols, a.name) & ~is_held(dur)
            end = np.maximum(end, np.where(on, dur, 0.0))
    return {
        "settle_from": onset + end,
        "settle_eps": np.where(has_cycle, eps, 0.0),
        "settle_k": float(strides),
        **{f"ref_{c}": ref[:, k] for k, c in enumerate(SETTLE_COORDS + SETTLE_DISC)},
        **{f"inv_{c}": inv[:, k] for k, c in enumerate(SETTLE_COORDS + SETTLE_DISC)},
    }
