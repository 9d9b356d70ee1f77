"""A calibration file: TOML in, a validated `Calibration` out (the reading to start from,
the inputs to search with their bounds, the push and knee cases the fitness scores), or an
InputError naming the file and field."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from kernels.params import (
    DEFAULT_READING,
    PARAM_INDEX,
    PI,
    Params,
    ReadingError,
    load_reading,
)
from kernels.validate import bounded, err, known_keys, load_toml, number, string, table
from pipeline.axes import AXES, AXIS, POLICY, WEIGHT_PREFIX, weight_axis
from pipeline.stages.config import ConfigError, parse_angle


@dataclass(frozen=True)
class PushCase:
    """A push of the axis table's default duration and window (`pipeline.axes`)."""

    force_N: float  # N
    phi_m_rad: float  # rad
    weight: float = 1.0
    # "survive", "fall" (the case scores when the walker falls) or "knee": no push, phi_m
    # switched at onset and held; scores |knee at BSP - phi_m| / 0.01 pi (capped at 5) over
    # the steady part after onset, plus 10 x the fraction of the run not survived
    expect: str = "survive"


@dataclass(frozen=True)
class Calibration:
    path: str
    model: str
    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    # per parameter: "log" (x = log(value / base); values of one sign) or "linear"
    # (x = (value - base) / (max - min); signed values such as tonic inputs)
    scales: tuple[str, ...] = ()
    starts: tuple[float, ...] = ()  # per parameter: the search's start (NaN: the reading's)
    # a φ_c policy (the phi_c_policy axis's choices): the window's (the paper's phi_m
    # window) or one that commands φ_c from the body (`Policy.commands`), which every walker
    # runs from its onset, v_ref the base reading's steady speed (its warm-up)
    phi_c_policy: str = str(POLICY.default)
    # > 0: the unpushed walker's speed and step period may differ from the base reading's
    # own steady gait (its warm-up) by this fraction; each tolerance of excess costs 1
    steady_tol: float = 0.0
    population: int = 64
    generations: int = 20
    seed: int = 1
    sigma0: float = 0.15
    t_end_s: float = 20.0
    dt_s: float = 5e-4
    t_stat_s: float = 6.0
    push_onset_s: float = 10.0
    push_onsets_s: tuple[float, ...] = ()  # several onsets per push case (overrides the above)
    closeness_weight: float = 0.01
    knee_weight: float = 1.0
    speed_range: tuple[float, float] = (0.5, 2.0)
    step_range: tuple[float, float] = (0.3, 1.0)  # s, step period (half a stride)
    pushes: tuple[PushCase, ...] = field(default=())
    out: str = "results/calibrate"


def load_calibration(path: str | Path) -> Calibration:
    """Read and validate a calibration file; every problem is a `ConfigError` naming the
    file and the field (the validation layer of `kernels.validate`)."""
    src = str(path)
    _, data = load_toml(path, ConfigError)
    known_keys(src, "", data, {"calibrate", "param", "push"}, ConfigError)
    kw = _calibrate_table(src, table(src, data, "calibrate", ConfigError))
    try:
        load_reading(kw.get("model", DEFAULT_READING))
    except ReadingError as e:
        raise ConfigError(str(e)) from None
    params = data.get("param", [])
    if not isinstance(params, list) or not params:
        raise ConfigError(f"{src}: param: at least one [[param]] with name, min, max is needed")
    if kw.get(POLICY.name, POLICY.default) not in POLICY.choices:
        raise ConfigError(f"{src}: calibrate.phi_c_policy: must be one of {list(POLICY.choices)}")
    searched = [_param(src, k, p) for k, p in enumerate(params)]
    names, lo, hi, scales, starts = zip(*searched, strict=True)
    pushes = tuple(_push(src, k, p) for k, p in enumerate(data.get("push", [])))
    return Calibration(
        path=src,
        names=tuple(names),
        lower=np.array(lo),
        upper=np.array(hi),
        scales=tuple(scales),
        starts=tuple(starts),
        pushes=pushes,
        **kw,
    )


def _calibrate_table(src: str, c: dict) -> dict:
    """The [calibrate] table's scalars, each typed and bounded as its `Calibration` field."""
    scalars = {f.name: f for f in fields(Calibration)}
    allowed = set(scalars) - {"path", "names", "lower", "upper", "pushes", "scales", "starts"}
    known_keys(src, "calibrate", c, allowed, ConfigError)
    kw: dict = {}
    blank = Calibration("", "", (), np.zeros(0), np.zeros(0))
    for k, v in c.items():
        default = getattr(blank, k)
        where = f"calibrate.{k}"
        if isinstance(default, str):
            kw[k] = string(src, where, v, ConfigError)
        elif isinstance(default, tuple):
            if not isinstance(v, list):
                raise err(src, where, "must be a list of numbers", ConfigError)
            kw[k] = tuple(number(src, f"{where}[{i}]", x, cls=ConfigError) for i, x in enumerate(v))
            if k != "push_onsets_s" and (len(kw[k]) != 2 or kw[k][0] > kw[k][1]):
                raise err(src, where, "must be [low, high] with low <= high", ConfigError)
        else:
            x = number(src, where, v, integer=isinstance(default, int), cls=ConfigError)
            if x < 0 or (x == 0 and k in _POSITIVE):
                need = "> 0" if k in _POSITIVE else ">= 0"
                raise err(src, where, f"must be {need}, got {v!r}", ConfigError)
            kw[k] = int(x) if isinstance(default, int) else x
    return kw


def _param(src: str, k: int, p: Any) -> tuple[str, float, float, str, float]:
    """One [[param]]: (name, min, max, scale, start or NaN), checked against the bounds of
    the model parameter, connection weight or controller axis it names."""
    if (
        not isinstance(p, dict)
        or not {"name", "min", "max"} <= set(p)
        or not set(p) <= {"name", "min", "max", "scale", "start"}
    ):
        raise ConfigError(f"{src}: param[{k}]: needs name, min, max (and optionally scale, start)")
    is_weight = isinstance(p["name"], str) and p["name"].startswith(WEIGHT_PREFIX)
    if is_weight:
        try:
            weight_axis(p["name"][len(WEIGHT_PREFIX) :])
        except KeyError as e:
            raise ConfigError(f"{src}: param[{k}].name: {e.args[0]}") from None
    elif p["name"] not in PARAM_INDEX and p["name"] not in INPUTS:
        raise ConfigError(
            f"{src}: param[{k}].name: unknown parameter {p['name']!r} (model parameters, "
            f'connection weights weights."i->j" and the controller inputs '
            f"{', '.join(INPUTS)})"
        )
    scale = string(src, f"param[{k}].scale", p.get("scale", "log"), ConfigError)
    if scale not in ("log", "linear"):
        raise ConfigError(f"{src}: param[{k}].scale: must be 'log' or 'linear', got {scale!r}")
    a, b = (number(src, f"param[{k}].{key}", p[key], cls=ConfigError) for key in ("min", "max"))
    if not a < b or (scale == "log" and not 0 < a):
        need = "0 < min < max" if scale == "log" else "min < max"
        raise ConfigError(f"{src}: param[{k}]: need {need}, got {a:g}, {b:g}")
    lims = (
        Params.bounds(p["name"])
        if p["name"] in PARAM_INDEX
        else (-math.inf, math.inf, False, False)
        if is_weight
        else (AXIS[p["name"]].lo, AXIS[p["name"]].hi, False, False)
    )
    for key, x in (("min", a), ("max", b)):
        bounded(src, f"param[{k}].{key}", x, *lims, cls=ConfigError)
    x0 = number(src, f"param[{k}].start", p["start"], cls=ConfigError) if "start" in p else None
    if x0 is not None and not a <= x0 <= b:
        raise ConfigError(f"{src}: param[{k}].start: must lie within min..max, got {x0:g}")
    if x0 is None and p["name"] in INPUTS:
        raise ConfigError(f"{src}: param[{k}].start: a controller input needs a start value")
    return p["name"], a, b, scale, math.nan if x0 is None else x0


def _push(src: str, k: int, p: Any) -> PushCase:
    """One [[push]] case: its force (N), phi_m (rad or over pi), weight and expectation."""
    if not isinstance(p, dict):
        raise ConfigError(f"{src}: push[{k}]: must be a table")
    keys = {"force_N", "phi_m", "phi_m_over_pi", "weight", "expect"}
    known_keys(src, f"push[{k}]", p, keys, ConfigError)
    if "force_N" not in p:
        raise ConfigError(f"{src}: push[{k}].force_N: missing")
    try:
        phim = parse_angle(p["phi_m"]) if "phi_m" in p else None
    except ValueError as e:
        raise ConfigError(f"{src}: push[{k}].phi_m: {e}") from None
    if phim is None:
        over = number(
            src, f"push[{k}].phi_m_over_pi", p.get("phi_m_over_pi", 0.05), cls=ConfigError
        )
        phim = over * PI
    expect = string(src, f"push[{k}].expect", p.get("expect", "survive"), ConfigError)
    if expect not in ("survive", "fall", "knee"):
        raise ConfigError(f"{src}: push[{k}].expect: must be 'survive', 'fall' or 'knee'")
    return PushCase(
        force_N=number(src, f"push[{k}].force_N", p["force_N"], cls=ConfigError),
        phi_m_rad=phim,
        weight=number(src, f"push[{k}].weight", p.get("weight", 1.0), cls=ConfigError),
        expect=expect,
    )


_POSITIVE = {"population", "generations", "t_end_s", "dt_s", "sigma0"}


# experiment inputs a calibration may search besides model parameters: the controller's axes
INPUTS = tuple(a.name for a in AXES if a.controller)
