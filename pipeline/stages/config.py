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
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from kernels.layout import MAX_STEPS
from kernels.params import ReadingError, load_reading
from kernels.validate import known_keys, load_toml, string, table
from pipeline.analysis.adaptive import AdaptiveSettings
from pipeline.axes import AXES as AXIS_TABLE
from pipeline.axes import AXIS, get_axis
from pipeline.stages.axis_values import (
    ConfigError,
    _err,
    _number,
    _read_axes,
    _sample,
    parse_angle,
)
from pipeline.stages.classify import Thresholds
from pipeline.stages.walker_table import WalkerTable

AXES = tuple(a.name for a in AXIS_TABLE)  # the fixed axes, in dataset order


DT_MAX_S = 2e-3  # s, the largest RK4 step configs and `simulate --dt` accept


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

    def meaning(self) -> dict:
        """What the config means for its results, as plain data: the sampling, the settings
        and thresholds that shape a walker's row (not `output` or `chunk_size`), the
        adaptive search's, and per axis a sha256 of its values over every walker (a grid is
        read in blocks, never expanded whole). A comment or whitespace edit leaves it as it
        is; the command line's --model, --no-early-exit and --friction-check are in it, as
        they act. A resume compares this, field by field (`meaning_differences`)."""
        st = {k: v for k, v in asdict(self.settings).items() if k not in ("output", "chunk_size")}
        axes = {}
        n, block = self.n_walkers, 1 << 16
        for name in self.walkers:
            h = hashlib.sha256()
            for a in range(0, n, block):
                col = self.walkers.take(np.arange(a, min(n, a + block)), (name,))[name]
                h.update(np.asarray(col, dtype=str if get_axis(name).is_text else float).tobytes())
            axes[name] = h.hexdigest()[:16]
        return {
            "sampling": self.sampling,
            "n_walkers": n,
            "settings": st,
            "classify": asdict(self.thresholds),
            "adaptive": asdict(self.adaptive) if self.adaptive else None,
            "force_range": list(self.force_range) if self.force_range else None,
            "axes": axes,
        }


def meaning_differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """The dotted fields in which two `SweepConfig.meaning` dicts differ, with the old and
    new values where they are short ('settings.horizon_s 10 -> 12', 'axes.force_N')."""
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if a == b:
            continue
        name = f"{prefix}{k}"
        if isinstance(a, dict) and isinstance(b, dict):
            out += meaning_differences(a, b, name + ".")
        elif prefix == "axes." or a is None or b is None:
            out.append(name if prefix == "axes." else f"{name} {a!r} -> {b!r}")
        else:
            out.append(f"{name} {a!r} -> {b!r}")
    return out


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


__all__ = [
    "AXES",
    "ConfigError",
    "Settings",
    "SweepConfig",
    "WalkerTable",
    "load_config",
    "parse_angle",
]
