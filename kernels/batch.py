"""Helpers that lay out per-walker input arrays for either backend."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from . import layout
from .neural import initial_state
from .params import PARAM_INDEX, Reading


def for_batch(reading: Reading, exp: np.ndarray, params: np.ndarray | None = None) -> Reading:
    """`reading` with the switches of its optional terms set to what the batch's experiment
    rows need, so that each is compiled only into the kernels that use it: ``ground =
    "rough"`` when any walker has rough ground (rough_sigma != 0), ``cpg_reset = "on"`` when
    any walker resets its CPG (cpg_reset != 0), ``friction = "on"`` when any walker measures
    its friction ratio (friction_check != 0), ``contact_friction = "cone"`` when the ground
    of any walker has a finite friction coefficient (the reading's mu_g, a walker's
    parameter row `params`, or a slippery patch)."""

    exp = np.asarray(exp)
    rough = bool(np.any(exp[..., layout.EXP["rough_sigma"]] != 0.0))
    reset = bool(np.any(exp[..., layout.EXP["cpg_reset"]] != 0.0))
    friction = bool(np.any(exp[..., layout.EXP["friction_check"]] != 0.0))
    mu = np.asarray(params)[..., PARAM_INDEX["mu_g"]] if params is not None else reading.params.mu_g
    patch = exp[..., layout.EXP["patch_end"]] > exp[..., layout.EXP["patch_x"]]
    cone = bool(
        np.any(np.isfinite(mu)) or np.any(patch & np.isfinite(exp[..., layout.EXP["patch_mu"]]))
    )
    v = replace(
        reading.variant,
        contact_friction="cone" if cone else "unlimited",
        ground="rough" if rough else "smooth",
        cpg_reset="on" if reset else "off",
        friction="on" if friction else "off",  # the slip's measures come with the cone
    )
    return reading if v == reading.variant else replace(reading, variant=v)


def row_keys(rows: np.ndarray) -> np.ndarray:
    """One hashable key per row of a 2-D float array, equal exactly where the rows are
    equal bit for bit (for `np.unique` over rows)."""
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    return rows.view(np.dtype((np.void, rows.itemsize * rows.shape[1]))).reshape(-1)


def exp_rows(n: int, **values: float | np.ndarray) -> np.ndarray:
    """Experiment inputs, shape (n, len(EXP_NAMES)); unnamed inputs mean 'no push'. Walkers
    of a sweep's axes get theirs from `pipeline.scenario`, which owns the axis rules."""
    defaults: dict[str, float | np.ndarray] = dict(layout.EXP_DEFAULTS)
    unknown = set(values) - set(defaults)
    if unknown:
        raise KeyError(f"unknown experiment inputs {sorted(unknown)}")
    defaults.update(values)
    out = np.empty((n, len(layout.EXP_NAMES)))
    for name, k in layout.EXP.items():
        out[:, k] = defaults[name]
    return out


def initial(reading: Reading, n: int, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(states, discrete states) of `n` walkers at the reading's start."""
    s0 = initial_state(reading)
    d0 = layout.initial_discrete(s0[0], t0)
    return np.tile(s0, (n, 1)), np.tile(d0, (n, 1))


def param_rows(reading: Reading, n: int) -> np.ndarray:
    """The reading's parameters repeated for `n` walkers, shape (n, len(PARAM_NAMES))."""
    return np.tile(reading.params.vector(), (n, 1))
