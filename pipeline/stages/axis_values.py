"""A sweep config's axis values: lists, ranges and random draws, each value checked against
its axis's bounds, every message naming the file and field (`ConfigError`)."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from kernels.params import MODEL_DIR, PARAM_FIELDS, PI
from kernels.validate import InputError, err, known_keys, number
from pipeline.axes import AXES as AXIS_TABLE
from pipeline.axes import PARAM_PREFIX, WEIGHT_PREFIX, Axis, get_axis, is_dynamic, weight_axis
from pipeline.stages.walker_table import MAX_WALKERS, WalkerTable, _column, _memory_available


class ConfigError(InputError):
    """Bad sweep config. Its message reads ``file: field: problem``."""


_PI_RE = re.compile(r"^\s*([-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?)\s*\*?\s*pi\s*$")


def parse_angle(v: Any) -> float:
    """A number in rad, or a string such as ``"0.05pi"`` (rad)."""
    if isinstance(v, str):
        m = _PI_RE.match(v)
        if not m:
            try:
                x = float(v)
            except ValueError:
                msg = f"not an angle: {v!r} (use a number in rad or e.g. '0.05pi')"
                raise ValueError(msg) from None
            if not math.isfinite(x):
                raise ValueError(f"must be finite, got {v!r}")
            return x
        return float(m.group(1)) * PI
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"not an angle: {v!r}")
    return float(v)


def _err(src: str, where: str, msg: str) -> ConfigError:
    return err(src, where, msg, ConfigError)


def _number(src: str, where: str, v: Any, *, integer: bool = False) -> float:
    return number(src, where, v, integer=integer, cls=ConfigError)


def _axis_values(
    src: str, ax: Axis, spec: Any, sampling: str, key: str | None = None, prefix: str = "axes"
) -> list:
    """The values of one axis from its spec: a list, a scalar, {start, stop, step} or (random
    sampling) {min, max}. `key` is the config key (an angle's ``*_over_pi`` alias); `prefix`
    the table it is in (for messages)."""
    where = f"{prefix}.{key or ax.name}"
    if ax.kind == "model":
        vals = spec if isinstance(spec, list) else [spec]
        out = []
        for k, v in enumerate(vals):
            if not isinstance(v, str) or not v:
                raise _err(src, f"{where}[{k}]", f"must be a model name, got {v!r}")
            if not (MODEL_DIR / f"{v}.toml").is_file() and not Path(v).is_file():
                raise _err(src, f"{where}[{k}]", f"no model reading {v!r} in kernels/models/")
            out.append(v)
        if not out:
            raise _err(src, where, "must not be empty")
        return out
    if ax.kind == "choice":
        vals = spec if isinstance(spec, list) else [spec]
        if not vals:
            raise _err(src, where, "must not be empty")
        for k, v in enumerate(vals):
            problem = ax.check(v)
            if problem:
                raise _err(src, f"{where}[{k}]" if len(vals) > 1 else where, problem)
        return list(vals)
    conv = parse_angle if ax.kind == "angle" and key is None else None
    if isinstance(spec, dict):
        keys = set(spec)
        if keys == {"start", "stop", "step"}:
            a, b, st = (_number(src, f"{where}.{k}", spec[k]) for k in ("start", "stop", "step"))
            if st <= 0:
                raise _err(src, f"{where}.step", f"must be > 0, got {spec['step']!r}")
            if b < a:
                raise _err(src, f"{where}.stop", f"must be >= start ({a}), got {b}")
            n = int(math.floor((b - a) / st + 1e-9)) + 1
            if n > 1_000_000:
                raise _err(src, where, f"range has {n} values; too many")
            vals = [a + k * st for k in range(n)]
        elif keys in ({"count"}, {"random"}, {"random", "seed"}):
            vals = _bounded_samples(src, where, ax, spec)
        elif keys == {"min", "max"}:
            if sampling not in ("random", "adaptive"):
                raise _err(src, where, "{min, max} ranges need sampling = 'random'")
            lo, hi = (_number(src, f"{where}.{k}", spec[k]) for k in ("min", "max"))
            if hi < lo:
                raise _err(src, f"{where}.max", f"must be >= min ({lo}), got {hi}")
            return [("uniform", lo, hi)]
        else:
            raise _err(
                src,
                where,
                "a range needs exactly {start, stop, step}, {count}, "
                "{random, seed} (or, for random sampling, {min, max})",
            )
    elif isinstance(spec, list):
        if not spec:
            raise _err(src, where, "must not be empty")
        vals = []
        for k, v in enumerate(spec):
            try:
                x = conv(v) if conv else _number(src, f"{where}[{k}]", v)
            except ValueError as e:
                if isinstance(e, ConfigError):
                    raise
                raise _err(src, f"{where}[{k}]", str(e)) from None
            vals.append(x)
    else:
        try:
            vals = [conv(spec) if conv else _number(src, where, spec)]
        except ValueError as e:
            if isinstance(e, ConfigError):
                raise
            raise _err(src, where, str(e)) from None
    return vals


def _bounded_samples(src: str, where: str, ax: Axis, spec: dict) -> list[float]:
    """Values spread over a bounded axis (e.g. onset_phase in [0, 1)): ``{count = n}`` is n
    evenly spaced values lo + (hi - lo) k / n; ``{random = n, seed = s}`` is n uniform draws
    from a generator seeded with s (default 0), sorted. Both are reproducible, and the same
    values serve every force (common random numbers)."""
    if not (math.isfinite(ax.lo) and math.isfinite(ax.hi)):
        raise _err(src, where, "{count} and {random} need an axis with finite bounds")
    key = "count" if "count" in spec else "random"
    n = int(_number(src, f"{where}.{key}", spec[key], integer=True))
    if not 1 <= n <= 100_000:
        raise _err(src, f"{where}.{key}", f"must be in 1..100000, got {n}")
    if key == "count":
        if ax.integer:  # whole numbers: 0 .. n - 1 (a seed axis)
            return [float(k) for k in range(n)]
        return [ax.lo + (ax.hi - ax.lo) * k / n for k in range(n)]
    seed = int(_number(src, f"{where}.seed", spec.get("seed", 0), integer=True))
    if seed < 0:
        raise _err(src, f"{where}.seed", f"must be >= 0, got {seed}")
    rng = np.random.default_rng(seed)
    if ax.integer:
        vals = np.sort(rng.choice(int(ax.hi - ax.lo) + 1, size=n, replace=False) + ax.lo)
        return [float(v) for v in vals]
    vals = np.sort(rng.uniform(ax.lo, ax.hi, n))
    return [float(v) for v in vals]


def _check_axis(
    src: str, ax: Axis, vals: list, where: str | None = None, prefix: str = "axes"
) -> None:
    """Every value (or random range end) of `vals` within the axis's bounds."""
    for k, v in enumerate(vals):
        items = [v[1], v[2]] if isinstance(v, tuple) else [v]
        for x in items:
            if ax.is_text:
                continue
            problem = ax.check(x)
            if problem:
                w = where or f"{prefix}.{ax.name}" + (f"[{k}]" if len(vals) > 1 else "")
                raise _err(src, w, problem)


def _scaled(vals: list, factor: float) -> list:
    return [
        ("uniform", v[1] * factor, v[2] * factor) if isinstance(v, tuple) else v * factor
        for v in vals
    ]


def _param_axes(src: str, table_: dict, where: str) -> dict[str, Any]:
    """``params.<name>`` specs of a table, given as a nested table or dotted quoted keys."""
    out: dict[str, Any] = {}
    nested = table_.get("params", {})
    if not isinstance(nested, dict):
        raise _err(src, f"{where}.params", "must be a table of model parameters")
    items = [(k, v) for k, v in nested.items()]
    items += [(k[len(PARAM_PREFIX) :], v) for k, v in table_.items() if k.startswith(PARAM_PREFIX)]
    for name, spec in items:
        if name not in PARAM_FIELDS:
            raise _err(src, f"{where}.params.{name}", f"unknown model parameter {name!r}")
        out[f"{PARAM_PREFIX}{name}"] = spec
    nested_w = table_.get("weights", {})
    if not isinstance(nested_w, dict):
        raise _err(src, f"{where}.weights", 'must be a table of connections, "i->j" = values')
    w_items = list(nested_w.items())
    w_items += [
        (k[len(WEIGHT_PREFIX) :], v) for k, v in table_.items() if k.startswith(WEIGHT_PREFIX)
    ]
    for key, spec in w_items:
        try:
            ax = weight_axis(key)
        except KeyError as e:
            raise _err(src, f"{where}.weights.{key}", e.args[0]) from None
        out[ax.name] = spec
    return out


def _dynamic_key(k: str) -> bool:
    """A ``params.*`` or ``weights.*`` key (or their tables), not a row of the axis table."""
    return k in ("params", "weights") or is_dynamic(k)


def _fixed_keys() -> set[str]:
    keys = {a.name for a in AXIS_TABLE}
    keys |= {a.over_pi_column for a in AXIS_TABLE if a.over_pi_column}
    return keys


def _read_axes(src: str, ax: dict, where: str, sampling: str, base_model: str) -> dict:
    """Every axis's values from one axes table (`where` names it in messages): the fixed
    rows of the axis table, then ``params.<name>``; an axis not given holds its default."""
    param_specs = _param_axes(src, ax, where)
    plain = {k: v for k, v in ax.items() if not _dynamic_key(k)}
    known_keys(src, where, plain, _fixed_keys(), ConfigError)
    axes: dict[str, list] = {}
    for a in AXIS_TABLE:
        alias = a.over_pi_column
        if alias and a.name in ax and alias in ax:
            raise _err(src, f"{where}.{alias}", f"give {a.name} or {alias}, not both")
        if alias and alias in ax:
            vals = _scaled(_axis_values(src, a, ax[alias], sampling, key=alias, prefix=where), PI)
        elif a.name in ax:
            vals = _axis_values(src, a, ax[a.name], sampling, prefix=where)
        elif a.kind == "model":
            vals = _axis_values(src, a, [base_model], sampling, prefix=where)
        else:
            vals = [a.default]
        _check_axis(src, a, vals, prefix=where)
        axes[a.name] = vals
    for n, spec in sorted(param_specs.items()):
        a = get_axis(n)
        vals = _axis_values(src, a, spec, sampling, prefix=where)
        _check_axis(src, a, vals, prefix=where)
        axes[n] = vals
    return axes


def _sample(
    src: str, data: dict, sampling: str, sw: dict, axes: dict, check_walkers: bool = True
) -> WalkerTable:
    """The walker table of [axes] (and [[walkers]]): a grid, a random sample or a list."""
    names = list(axes)
    if sampling == "grid":
        return _grid(src, data, axes, check_walkers)
    if sampling == "random":
        cols = _random(src, sw, names, axes)
    else:
        cols = _listed(src, data, names, axes)
    out = {a: _column(a, c) for a, c in zip(names, cols, strict=True)}
    if len(out["force_N"]) == 0:
        raise _err(src, "axes", "the sweep has no walkers")
    return WalkerTable(columns=out)


def _grid(src: str, data: dict, axes: dict, check_walkers: bool) -> WalkerTable:
    """Every combination of the axes' values, kept as the axes (expanded chunk by chunk)."""
    for a in axes:
        if any(isinstance(v, tuple) for v in axes[a]):
            raise _err(src, f"axes.{a}", "{min, max} ranges need sampling = 'random'")
    if check_walkers and "walkers" in data:
        raise _err(src, "walkers", "an explicit list needs sampling = 'list'")
    n = math.prod(len(axes[a]) for a in axes)
    if n > MAX_WALKERS:
        raise _err(src, "axes", f"the grid has {n:.3g} walkers; at most {MAX_WALKERS:.0e}")
    if n == 0:
        raise _err(src, "axes", "the sweep has no walkers")
    return WalkerTable(grid=dict(axes))


def _random(src: str, sw: dict, names: list[str], axes: dict) -> list[Any]:
    """`sweep.n` walkers drawn with `sweep.seed`: uniform on a {min, max} range, else one of
    the listed values; refused if the table would not fit in half the available memory."""
    n_given = sw.get("n")
    if n_given is None:
        raise _err(src, "sweep.n", "random sampling needs n")
    n = int(_number(src, "sweep.n", n_given, integer=True))
    if n <= 0:
        raise _err(src, "sweep.n", f"must be > 0, got {n}")
    if n > MAX_WALKERS:
        raise _err(src, "sweep.n", f"must be <= {MAX_WALKERS:.0e}, got {n}")
    seed = int(_number(src, "sweep.seed", sw.get("seed", 0), integer=True))
    if seed < 0:
        raise _err(src, "sweep.seed", f"must be >= 0, got {seed}")
    need = n * len(names) * 8 * 2  # B: the columns, and one draw in flight
    avail = _memory_available()
    if avail is not None and need > avail // 2:
        raise _err(
            src,
            "sweep.n",
            f"{n:.3g} random walkers need about {need / 2**30:.1f} "
            f"GiB for the walker table; this machine has {avail / 2**30:.1f} GiB "
            f"available, enough for about {avail // 2 // (len(names) * 16):.2g} "
            "walkers (a grid needs no table: it is expanded chunk by chunk)",
        )
    rng = np.random.default_rng(seed)
    cols: list[Any] = []
    for a in names:
        vals = axes[a]
        if len(vals) == 1 and isinstance(vals[0], tuple):
            cols.append(rng.uniform(vals[0][1], vals[0][2], n))
        else:
            if any(isinstance(v, tuple) for v in vals):
                raise _err(src, f"axes.{a}", "mix of list and range")
            cols.append(_column(a, vals)[rng.integers(0, len(vals), n)])
    return cols


def _listed(src: str, data: dict, names: list[str], axes: dict) -> list[Any]:
    """The [[walkers]] list, one table per walker; an axis a walker does not give takes
    [axes]'s single value. `names` gains the ``params.*`` a walker sets."""
    rows = data.get("walkers")
    if not isinstance(rows, list) or not rows:
        raise _err(src, "walkers", "sampling = 'list' needs a non-empty [[walkers]] list")
    row_params: list[dict] = []
    for k, row in enumerate(rows):
        if not isinstance(row, dict):
            raise _err(src, f"walkers[{k}]", "must be a table")
        row_params.append(_param_axes(src, row, f"walkers[{k}]"))
        plain = {c: v for c, v in row.items() if not _dynamic_key(c)}
        known_keys(src, f"walkers[{k}]", plain, _fixed_keys(), ConfigError)
    for n_ in sorted({n_ for rp in row_params for n_ in rp} - set(names)):
        names.append(n_)  # a parameter set per walker: default to the reading's value
        axes[n_] = [None]
    cols_d: dict[str, list] = {a: [] for a in names}
    for k, row in enumerate(rows):
        for a in names:
            ax = get_axis(a)
            alias = ax.over_pi_column
            if alias and alias in row:
                v = _scaled(_axis_values(src, ax, [row[alias]], "list", key=alias), PI)
            elif a in row_params[k]:
                v = _axis_values(src, ax, [row_params[k][a]], "list")
            elif a in row:
                v = _axis_values(src, ax, [row[a]], "list")
            else:
                v = [axes[a][0]]
            if v[0] is not None:
                _check_axis(src, ax, v, f"walkers[{k}].{a}")
            cols_d[a].append(v[0])
    for a in names:  # unset parameters of a partly swept params axis: the reading's value
        if _dynamic_key(a) and any(v is None for v in cols_d[a]):
            raise _err(src, f"walkers.{a}", "give it on every walker, or in [axes]")
    return [cols_d[a] for a in names]
