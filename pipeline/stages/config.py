"""Sweep configs: TOML in, a validated `SweepConfig` out, or a `ConfigError` naming the field.

Layout of a sweep file::

    [sweep]      name, model (a kernels/models name or a path), sampling = "grid" | "list"
                 | "random", n and seed (random only)
    [axes]       the axes of `pipeline.axes.AXES` (force_N, onset_phase, push_duration_s,
                 phi_m in rad or phi_m_over_pi, window_s, model) and any model parameter as
                 ``params.<name>`` -- each a list or {start, stop, step} (stop inclusive);
                 for random sampling also {min, max}
    [[walkers]]  explicit list (sampling = "list"): one table per walker with the axis keys
    [adaptive]   sampling = "adaptive": force_N = {min, max} is searched per condition
                 (`pipeline.analysis.adaptive.AdaptiveSettings`)
    [settings]   horizon_s, dt_s, warmup_s, chunk_size, output, fig3_traces, early_exit,
                 early_exit_eps, early_exit_strides, friction_check
    [classify]   thresholds of `pipeline.stages.classify.Thresholds`

Every value is checked against its axis's bounds; every message names the file and field.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from kernels.layout import MAX_STEPS
from kernels.params import MODEL_DIR, PARAM_FIELDS, PI, ReadingError, load_reading
from kernels.validate import InputError, err, known_keys, load_toml, number, string, table
from pipeline.analysis.adaptive import AdaptiveSettings
from pipeline.axes import AXES as AXIS_TABLE
from pipeline.axes import AXIS, PARAM_PREFIX, WEIGHT_PREFIX, Axis, get_axis, is_dynamic, weight_axis
from pipeline.scenario import resolve_follows
from pipeline.stages.classify import Thresholds

MAX_WALKERS = 10**8  # walkers one sweep may hold; beyond it the table alone needs many GiB


class ConfigError(InputError):
    """Bad sweep config. Its message reads ``file: field: problem``."""


AXES = tuple(a.name for a in AXIS_TABLE)  # the fixed axes, in dataset order


def _follows(name: str) -> str | None:
    """The axis an unset value of axis `name` takes (`Axis.follows`), if any."""
    return None if is_dynamic(name) else AXIS[name].follows


_PI_RE = re.compile(r"^\s*([-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?)\s*\*?\s*pi\s*$")
DT_MAX_S = 2e-3  # s, the largest RK4 step configs and `simulate --dt` accept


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


@dataclass(frozen=True)
class Settings:
    horizon_s: float = 10.0  # simulated after push onset (s)
    dt_s: float = 5e-4  # RK4 step (s)
    warmup_s: float = 10.0  # unperturbed gait before the snapshot cycle (s)
    chunk_size: int = 1024  # walkers per kernel call
    output: str = ""  # default output directory (the CLI's --out wins)
    fig3_traces: bool = True  # record the report's four Fig. 3 walkers with the sweep
    early_exit: bool = True  # retire walkers once back on the limit cycle (--no-early-exit)
    early_exit_eps: float = 0.05  # 1, scaled distance from the cycle's section state
    early_exit_strides: int = 3  # consecutive close leg A touchdowns
    # measure each walker's peak friction ratio |F_t| / F_n (friction_ratio_peak; the
    # kernel variant with the check is compiled in only then)
    friction_check: bool = False


class WalkerTable(Mapping):
    """The sweep's walkers: one column per axis. A grid is kept as its axes' values and
    expanded only for the rows asked for (`take`), so a 1e6-walker grid costs a chunk's
    memory, not the table's; list and random samples are stored as columns. Row order is
    C order over the axes (the last axis fastest), as `itertools.product` gives it."""

    def __init__(
        self, columns: dict[str, np.ndarray] | None = None, grid: dict[str, list] | None = None
    ):
        self._parts: list[WalkerTable] | None = None
        self._offsets = np.zeros(1, dtype=np.int64)  # first walker id of each part
        self._cols = columns
        self._grid = None if grid is None else {k: _column(k, v) for k, v in grid.items()}
        self._shape: tuple[int, ...] = () if self._grid is None else self._grid_shape(self._grid)

    @staticmethod
    def _grid_shape(grid: dict[str, np.ndarray]) -> tuple[int, ...]:
        return tuple(len(v) for v in grid.values())

    def _columns(self) -> dict[str, np.ndarray]:
        assert self._cols is not None, "a grid or a union has no stored columns"
        return self._cols

    @classmethod
    def union(cls, parts: list[WalkerTable]) -> WalkerTable:
        """The walkers of `parts` one after the other (a `[[grids]]` config), each kept lazy;
        every part has the same columns."""
        t = cls(columns={})
        t._cols = None
        t._parts = list(parts)
        names = list(parts[0])
        for p in parts[1:]:
            if list(p) != names:
                raise ValueError("the grids of a union must have the same axes")
        t._offsets = np.cumsum([0] + [p.n for p in parts])
        return t

    @property
    def n(self) -> int:
        if self._parts is not None:
            return int(self._offsets[-1])
        return math.prod(self._shape) if self._grid is not None else len(self._columns()["force_N"])

    def __getitem__(self, name: str) -> np.ndarray:
        if self._grid is None and self._parts is None:
            return self._columns()[name]
        return self.take(np.arange(self.n), (name,))[name]

    def _names(self):
        if self._parts is not None:
            return self._parts[0]._names()
        return self._grid if self._grid is not None else self._columns()

    def __iter__(self):
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    def take(self, ids: np.ndarray, names: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """The rows `ids` (walker ids), as one array per axis, with the follow rule applied
        (`scenario.resolve_follows`: an unset slow-side gain is the walker's own gain)."""
        names = tuple(names or tuple(self))
        extra = tuple(f for n in names if (f := _follows(n)) and f not in names)
        out = resolve_follows(self._take(ids, names + extra))
        for k in extra:
            del out[k]
        return out

    def _take(self, ids: np.ndarray, names: tuple[str, ...]) -> dict[str, np.ndarray]:
        ids = np.asarray(ids, dtype=np.int64)
        if self._parts is not None:
            part = np.searchsorted(self._offsets, ids, side="right") - 1
            out = {
                k: np.empty(len(ids), dtype=object if get_axis(k).is_text else float) for k in names
            }
            for j in np.unique(part):
                sel = part == j
                got = self._parts[j]._take(ids[sel] - self._offsets[j], names)
                for k in names:
                    out[k][sel] = got[k]
            return out
        if self._grid is None:
            cols = self._columns()
            return {k: cols[k][ids] for k in names}
        idx = np.unravel_index(ids, self._shape)
        pos = {k: i for i, k in enumerate(self._grid)}
        return {k: self._grid[k][idx[pos[k]]] for k in names}

    def unique(self, name: str) -> list:
        """The distinct values of column `name`, sorted (without expanding a grid)."""
        if self._parts is not None:
            return sorted({v for p in self._parts for v in p.unique(name)})
        col = self._grid[name] if self._grid is not None else self._columns()[name]
        return sorted(set(col.tolist()))

    def with_constant(self, name: str, value: Any) -> WalkerTable:
        """The same walkers with column `name` set to `value` on every row."""
        if self._parts is not None:
            return WalkerTable.union([p.with_constant(name, value) for p in self._parts])
        if self._grid is None:
            cols = self._columns()
            col = np.full(self.n, value, dtype=cols[name].dtype)
            return WalkerTable(columns={**cols, name: col})
        return WalkerTable(
            grid={
                **{k: list(v) for k, v in self._grid.items()},
                name: [value] * len(self._grid[name]),
            }
        )


def _memory_available() -> int | None:
    """Bytes of memory available now (Linux MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def _column(name: str, values) -> np.ndarray:
    return np.asarray(values, dtype=object if get_axis(name).is_text else np.float64)


@dataclass(frozen=True)
class SweepConfig:
    path: str
    text: str
    name: str
    sampling: str
    walkers: WalkerTable  # one column per axis, each of length n_walkers
    settings: Settings
    thresholds: Thresholds
    models: tuple[str, ...] = field(default=())
    adaptive: AdaptiveSettings | None = None  # sampling = "adaptive": the search's settings
    force_range: tuple[float, float] | None = None  # adaptive: (min, max) N

    @property
    def n_walkers(self) -> int:
        return self.walkers.n

    @property
    def axis_names(self) -> tuple[str, ...]:
        """Every axis of the walker table: the fixed ones, then any ``params.*``."""
        return tuple(self.walkers)

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()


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
    keys = set(AXES)
    keys |= {a.over_pi_column for a in AXIS_TABLE if a.over_pi_column}
    return keys


def load_config(path: str | Path) -> SweepConfig:
    """Read and validate a sweep config; raises `ConfigError` on any problem."""
    text, data = load_toml(path, ConfigError)
    return config_from_dict(data, str(path), text)


def _settings(src: str, st: dict) -> Settings:
    known_keys(src, "settings", st, {f.name for f in fields(Settings)}, ConfigError)
    sv: dict[str, Any] = {}
    for f in fields(Settings):
        if f.name not in st:
            continue
        v = st[f.name]
        if f.name == "output":
            sv["output"] = string(src, "settings.output", v, ConfigError)
            continue
        if isinstance(f.default, bool):
            if not isinstance(v, bool):
                raise _err(src, f"settings.{f.name}", f"must be true or false, got {v!r}")
            sv[f.name] = v
            continue
        integer = isinstance(f.default, int)
        x = _number(src, f"settings.{f.name}", v, integer=integer)
        if x <= 0:
            raise _err(src, f"settings.{f.name}", f"must be > 0, got {v!r}")
        sv[f.name] = int(x) if integer else x
    settings = Settings(**sv)
    if settings.dt_s > DT_MAX_S:
        raise _err(
            src, "settings.dt_s", f"must be <= {DT_MAX_S:g} s for a stable RK4, got {settings.dt_s}"
        )
    for name in ("horizon_s", "warmup_s"):  # one kernel call counts its steps in int32
        if round(getattr(settings, name) / settings.dt_s) > MAX_STEPS:
            limit = MAX_STEPS * settings.dt_s
            raise _err(
                src,
                f"settings.{name}",
                f"must be <= {limit:.4g} s at dt_s = "
                f"{settings.dt_s:g} s ({MAX_STEPS} steps), got {getattr(settings, name):g}",
            )
    return settings


def _thresholds(src: str, cl: dict) -> Thresholds:
    known_keys(src, "classify", cl, {f.name for f in fields(Thresholds)}, ConfigError)
    for k, v in cl.items():
        integer = isinstance(getattr(Thresholds(), k), int)
        x = _number(src, f"classify.{k}", v, integer=integer)
        if k != "h_fall_m" and x < 0:
            raise _err(src, f"classify.{k}", f"must be >= 0, got {v!r}")
    return Thresholds.from_dict(cl)


def config_from_dict(data: dict, src: str = "<config>", text: str = "") -> SweepConfig:
    """Validate parsed TOML into a `SweepConfig`; every axis is read through `pipeline.axes`."""
    tables = {"sweep", "axes", "grids", "walkers", "settings", "classify", "adaptive"}
    known_keys(src, "", data, tables, ConfigError)
    sw = table(src, data, "sweep", ConfigError)
    known_keys(src, "sweep", sw, {"name", "model", "sampling", "n", "seed"}, ConfigError)
    sampling = sw.get("sampling", "grid")
    if sampling not in ("grid", "list", "random", "adaptive"):
        raise _err(
            src,
            "sweep.sampling",
            f"must be 'grid', 'list', 'random' or 'adaptive', got {sampling!r}",
        )
    adaptive = _adaptive(src, data, sampling)
    name = string(src, "sweep.name", sw.get("name", Path(src).stem), ConfigError)
    base_model = sw.get("model", AXIS["model"].default)
    settings = _settings(src, table(src, data, "settings", ConfigError))
    thresholds = _thresholds(src, table(src, data, "classify", ConfigError))
    # axes: the fixed table rows, then params.<name>
    ax = table(src, data, "axes", ConfigError)
    axes = _read_axes(src, ax, "axes", sampling, base_model)
    grids = data.get("grids")
    if grids is not None:  # a union of grids, each [axes] with some axes replaced
        if sampling != "grid":
            raise _err(src, "grids", "a union of [[grids]] needs sampling = 'grid'")
        if not isinstance(grids, list) or not grids or not all(isinstance(g, dict) for g in grids):
            raise _err(src, "grids", "must be a non-empty list of tables ([[grids]])")
        parts: list = []
        first: dict = {}
        for k, g in enumerate(grids):
            merged = dict(ax)
            for key in g:  # an axis given here replaces [axes]'s, under either of its names
                for a in AXIS_TABLE:
                    if key in (a.name, a.over_pi_column):
                        merged.pop(a.name, None)
                        if a.over_pi_column:
                            merged.pop(a.over_pi_column, None)
            merged.update(g)
            if isinstance(ax.get("params"), dict) and isinstance(g.get("params"), dict):
                # a grid's params table adds to [axes]'s, axis by axis, not in its place
                merged["params"] = {**ax["params"], **g["params"]}
            sub = _read_axes(src, merged, f"grids[{k}]", sampling, base_model)
            first = first or sub
            if set(sub) != set(first):
                miss = sorted(set(first) ^ set(sub))
                raise _err(
                    src,
                    f"grids[{k}]",
                    f"every grid needs the same params.* axes: "
                    f"{', '.join(miss)} is given in one grid and not in another",
                )
            parts.append(_sample(src, data, "grid", sw, sub, check_walkers=False))
        walkers = WalkerTable.union(parts)
        return _finish(src, text, name, sampling, walkers, settings, thresholds, None, None)
    force_range = None
    if adaptive is not None:  # forces are chosen as the search goes: the table holds 0 N
        f = axes["force_N"]
        if len(f) != 1 or not isinstance(f[0], tuple):
            raise _err(src, "axes.force_N", "adaptive sampling needs a range {min, max}")
        force_range = (f[0][1], f[0][2])
        if force_range[0] > 0 or force_range[1] < 0:
            raise _err(src, "axes.force_N", "the range must contain 0 N (min <= 0 <= max)")
        axes["force_N"] = [0.0]
    walkers = _sample(src, data, "grid" if adaptive else sampling, sw, axes)
    return _finish(src, text, name, sampling, walkers, settings, thresholds, adaptive, force_range)


def _finish(
    src, text, name, sampling, walkers, settings, thresholds, adaptive, force_range
) -> SweepConfig:
    for m in walkers.unique("model"):
        try:
            load_reading(m)
        except ReadingError as e:
            raise ConfigError(str(e)) from None
    return SweepConfig(
        path=src,
        text=text,
        name=name,
        sampling=sampling,
        walkers=walkers,
        settings=settings,
        thresholds=thresholds,
        models=tuple(walkers.unique("model")),
        adaptive=adaptive,
        force_range=force_range,
    )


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


def _adaptive(src: str, data: dict, sampling: str) -> AdaptiveSettings | None:
    """The `[adaptive]` table (only with sampling = 'adaptive')."""
    tbl = table(src, data, "adaptive", ConfigError)
    if sampling != "adaptive":
        if "adaptive" in data:
            raise _err(src, "adaptive", "needs sampling = 'adaptive'")
        return None
    known_keys(src, "adaptive", tbl, {f.name for f in fields(AdaptiveSettings)}, ConfigError)
    kw: dict[str, Any] = {}
    for f in fields(AdaptiveSettings):
        if f.name in tbl:
            integer = isinstance(f.default, int)
            x = _number(src, f"adaptive.{f.name}", tbl[f.name], integer=integer)
            if x <= 0 or (f.name == "initial_forces" and x < 3):
                raise _err(
                    src,
                    f"adaptive.{f.name}",
                    f"must be {'>= 3' if f.name == 'initial_forces' else '> 0'}, got {tbl[f.name]!r}",
                )
            kw[f.name] = int(x) if integer else x
    return AdaptiveSettings(**kw)


def _sample(
    src: str, data: dict, sampling: str, sw: dict, axes: dict, check_walkers: bool = True
) -> WalkerTable:
    names = list(axes)
    if sampling == "grid":
        for a in names:
            if any(isinstance(v, tuple) for v in axes[a]):
                raise _err(src, f"axes.{a}", "{min, max} ranges need sampling = 'random'")
        if check_walkers and "walkers" in data:
            raise _err(src, "walkers", "an explicit list needs sampling = 'list'")
        n = math.prod(len(axes[a]) for a in names)
        if n > MAX_WALKERS:
            raise _err(src, "axes", f"the grid has {n:.3g} walkers; at most {MAX_WALKERS:.0e}")
        if n == 0:
            raise _err(src, "axes", "the sweep has no walkers")
        return WalkerTable(grid={a: axes[a] for a in names})
    elif sampling == "random":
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
    else:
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
                where = f"walkers[{k}].{a}"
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
                    _check_axis(src, ax, v, where)
                cols_d[a].append(v[0])
        for a in names:  # unset parameters of a partly swept params axis: the reading's value
            if _dynamic_key(a) and any(v is None for v in cols_d[a]):
                raise _err(src, f"walkers.{a}", "give it on every walker, or in [axes]")
        cols = [cols_d[a] for a in names]
    out = {a: _column(a, c) for a, c in zip(names, cols, strict=True)}
    if len(out["force_N"]) == 0:
        raise _err(src, "axes", "the sweep has no walkers")
    return WalkerTable(columns=out)
