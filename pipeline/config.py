"""Sweep configs: TOML in, a validated `SweepConfig` out, or a `ConfigError` naming the field.

Layout of a sweep file::

    [sweep]      name, model (a configs/model name), sampling = "grid" | "list" | "random",
                 n and seed (random only)
    [axes]       force_N, onset_phase, push_duration_s, phi_m (rad; or phi_m_over_pi),
                 window_s, model -- each a list or {start, stop, step} (stop inclusive);
                 for random sampling also {min, max}
    [[walkers]]  explicit list (sampling = "list"): one table per walker with the axis keys
    [settings]   horizon_s, dt_s, warmup_s, chunk_size, output
    [classify]   thresholds of `pipeline.classify.Thresholds`
"""

from __future__ import annotations

import hashlib
import itertools
import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from kernels.params import MODEL_DIR, PI, ReadingError, load_reading

from .classify import Thresholds


class ConfigError(ValueError):
    """Bad sweep config. Its message reads ``file: field: problem``."""


AXES = ("force_N", "onset_phase", "push_duration_s", "phi_m", "window_s", "model")
AXIS_DEFAULTS: dict[str, Any] = {
    "force_N": [0.0],
    "onset_phase": [0.0],
    "push_duration_s": [0.5],
    "phi_m": [0.05 * PI],
    "window_s": [2.0],
    "model": ["walking"],
}
_PI_RE = re.compile(r"^\s*([-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?)\s*\*?\s*pi\s*$")


def parse_angle(v: Any) -> float:
    """A number in rad, or a string such as ``"0.05pi"`` (rad)."""
    if isinstance(v, str):
        m = _PI_RE.match(v)
        if not m:
            try:
                return float(v)
            except ValueError:
                msg = f"not an angle: {v!r} (use a number in rad or e.g. '0.05pi')"
                raise ValueError(msg) from None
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


@dataclass(frozen=True)
class SweepConfig:
    path: str
    text: str
    name: str
    sampling: str
    walkers: dict[str, np.ndarray]  # one entry per axis, each of length n_walkers
    settings: Settings
    thresholds: Thresholds
    models: tuple[str, ...] = field(default=())

    @property
    def n_walkers(self) -> int:
        return len(self.walkers["force_N"])

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()


def _err(src: str, where: str, msg: str) -> ConfigError:
    return ConfigError(f"{src}: {where}: {msg}")


def _number(src: str, where: str, v: Any, *, integer: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _err(src, where, f"must be a number, got {v!r}")
    if not math.isfinite(v):
        raise _err(src, where, f"must be finite, got {v!r}")
    if integer and (not isinstance(v, int)):
        raise _err(src, where, f"must be an integer, got {v!r}")
    return float(v)


def _axis_values(src: str, name: str, spec: Any, sampling: str) -> list:
    where = f"axes.{name}"
    if name == "model":
        vals = spec if isinstance(spec, list) else [spec]
        out = []
        for k, v in enumerate(vals):
            if not isinstance(v, str) or not v:
                raise _err(src, f"{where}[{k}]", f"must be a model name, got {v!r}")
            if not (MODEL_DIR / f"{v}.toml").is_file() and not Path(v).is_file():
                raise _err(src, f"{where}[{k}]", f"no model reading {v!r} in configs/model/")
            out.append(v)
        if not out:
            raise _err(src, where, "must not be empty")
        return out
    conv = parse_angle if name == "phi_m" else None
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
        elif keys == {"min", "max"}:
            if sampling != "random":
                raise _err(src, where, "{min, max} ranges need sampling = 'random'")
            lo, hi = (_number(src, f"{where}.{k}", spec[k]) for k in ("min", "max"))
            if hi < lo:
                raise _err(src, f"{where}.max", f"must be >= min ({lo}), got {hi}")
            return [("uniform", lo, hi)]
        else:
            raise _err(src, where, "a range needs exactly {start, stop, step} (or {min, max})")
    elif isinstance(spec, list):
        if not spec:
            raise _err(src, where, "must not be empty")
        vals = []
        for k, v in enumerate(spec):
            try:
                x = conv(v) if conv else _number(src, f"{where}[{k}]", v)
            except ValueError as e:
                raise _err(src, f"{where}[{k}]", str(e)) from None
            if not math.isfinite(x):
                raise _err(src, f"{where}[{k}]", f"must be finite, got {v!r}")
            vals.append(x)
    else:
        try:
            vals = [conv(spec) if conv else _number(src, where, spec)]
        except ValueError as e:
            raise _err(src, where, str(e)) from None
    return vals


def _check_axis(src: str, name: str, vals: list) -> None:
    for k, v in enumerate(vals):
        if isinstance(v, tuple):  # random range
            lo, hi = v[1], v[2]
            items = [lo, hi]
        else:
            items = [v]
        for x in items:
            where = f"axes.{name}" + (f"[{k}]" if len(vals) > 1 else "")
            if name == "onset_phase" and not (0.0 <= x < 1.0):
                raise _err(src, where, f"must be in [0, 1), got {x}")
            if name == "push_duration_s" and x <= 0:
                raise _err(src, where, f"must be > 0, got {x}")
            if name == "window_s" and x < 0:
                raise _err(src, where, f"must be >= 0, got {x}")


def _table(src: str, data: dict, key: str) -> dict:
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise _err(src, key, "must be a table")
    return t


def _unknown(src: str, prefix: str, table: dict, allowed) -> None:
    for k in table:
        if k not in allowed:
            raise _err(src, f"{prefix}.{k}" if prefix else k, "unknown key")


def load_config(path: str | Path) -> SweepConfig:
    """Read and validate a sweep config; raises `ConfigError` on any problem."""
    src = str(path)
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{src}: file not found")
    text = p.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{src}: invalid TOML: {e}") from None
    return config_from_dict(data, src, text)


def config_from_dict(data: dict, src: str = "<config>", text: str = "") -> SweepConfig:
    _unknown(src, "", data, {"sweep", "axes", "walkers", "settings", "classify"})
    sw = _table(src, data, "sweep")
    _unknown(src, "sweep", sw, {"name", "model", "sampling", "n", "seed"})
    sampling = sw.get("sampling", "grid")
    if sampling not in ("grid", "list", "random"):
        raise _err(src, "sweep.sampling", f"must be 'grid', 'list' or 'random', got {sampling!r}")
    name = sw.get("name", Path(src).stem)
    if not isinstance(name, str):
        raise _err(src, "sweep.name", f"must be a string, got {name!r}")
    base_model = sw.get("model", "walking")
    # settings
    st = _table(src, data, "settings")
    _unknown(src, "settings", st, {f.name for f in fields(Settings)})
    sv: dict[str, Any] = {}
    for f in fields(Settings):
        if f.name not in st:
            continue
        v = st[f.name]
        if f.name == "output":
            if not isinstance(v, str):
                raise _err(src, "settings.output", f"must be a string, got {v!r}")
            sv["output"] = v
            continue
        x = _number(src, f"settings.{f.name}", v, integer=f.name == "chunk_size")
        if x <= 0:
            raise _err(src, f"settings.{f.name}", f"must be > 0, got {v!r}")
        sv[f.name] = int(x) if f.name == "chunk_size" else x
    settings = Settings(**sv)
    if settings.dt_s > 2e-3:
        raise _err(src, "settings.dt_s", f"must be <= 2e-3 s for a stable RK4, got {settings.dt_s}")
    # classifier
    cl = _table(src, data, "classify")
    _unknown(src, "classify", cl, {f.name for f in fields(Thresholds)})
    for k, v in cl.items():
        integer = isinstance(getattr(Thresholds(), k), int)
        x = _number(src, f"classify.{k}", v, integer=integer)
        if k != "h_fall_m" and x < 0:
            raise _err(src, f"classify.{k}", f"must be >= 0, got {v!r}")
    thresholds = Thresholds.from_dict(cl)
    # axes
    ax = _table(src, data, "axes")
    _unknown(src, "axes", ax, set(AXES) | {"phi_m_over_pi"})
    if "phi_m" in ax and "phi_m_over_pi" in ax:
        raise _err(src, "axes.phi_m_over_pi", "give phi_m or phi_m_over_pi, not both")
    axes: dict[str, list] = {}
    for a in AXES:
        if a == "phi_m" and "phi_m_over_pi" in ax:
            vals = _axis_values(src, "phi_m_over_pi", ax["phi_m_over_pi"], sampling)
            vals = [
                ("uniform", v[1] * PI, v[2] * PI) if isinstance(v, tuple) else v * PI for v in vals
            ]
        elif a in ax:
            vals = _axis_values(src, a, ax[a], sampling)
        elif a == "model":
            vals = [base_model]
        else:
            vals = list(AXIS_DEFAULTS[a])
        _check_axis(src, a, vals)
        axes[a] = vals
    if "model" not in ax:
        _axis_values(src, "model", [base_model], sampling)
    walkers = _sample(src, data, sampling, sw, axes)
    for m in sorted(set(walkers["model"])):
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
        models=tuple(sorted(set(walkers["model"]))),
    )


def _sample(src: str, data: dict, sampling: str, sw: dict, axes: dict) -> dict[str, np.ndarray]:
    names = AXES
    if sampling == "grid":
        for a in names:
            if any(isinstance(v, tuple) for v in axes[a]):
                raise _err(src, f"axes.{a}", "{min, max} ranges need sampling = 'random'")
        if "walkers" in data:
            raise _err(src, "walkers", "an explicit list needs sampling = 'list'")
        combos = list(itertools.product(*(axes[a] for a in names)))
        cols = list(zip(*combos, strict=True))
    elif sampling == "random":
        n = sw.get("n")
        if n is None:
            raise _err(src, "sweep.n", "random sampling needs n")
        n = int(_number(src, "sweep.n", n, integer=True))
        if n <= 0:
            raise _err(src, "sweep.n", f"must be > 0, got {n}")
        seed = int(_number(src, "sweep.seed", sw.get("seed", 0), integer=True))
        rng = np.random.default_rng(seed)
        cols = []
        for a in names:
            vals = axes[a]
            if len(vals) == 1 and isinstance(vals[0], tuple):
                cols.append(list(rng.uniform(vals[0][1], vals[0][2], n)))
            else:
                if any(isinstance(v, tuple) for v in vals):
                    raise _err(src, f"axes.{a}", "mix of list and range")
                cols.append([vals[i] for i in rng.integers(0, len(vals), n)])
    else:
        rows = data.get("walkers")
        if not isinstance(rows, list) or not rows:
            raise _err(src, "walkers", "sampling = 'list' needs a non-empty [[walkers]] list")
        cols_d: dict[str, list] = {a: [] for a in names}
        for k, row in enumerate(rows):
            if not isinstance(row, dict):
                raise _err(src, f"walkers[{k}]", "must be a table")
            _unknown(src, f"walkers[{k}]", row, set(names) | {"phi_m_over_pi"})
            for a in names:
                if a == "phi_m" and "phi_m_over_pi" in row:
                    v = [
                        x * PI
                        for x in _axis_values(src, "phi_m_over_pi", [row[a + "_over_pi"]], "list")
                    ]
                elif a in row:
                    v = _axis_values(src, a, [row[a]], "list")
                else:
                    v = [axes[a][0]]
                try:
                    _check_axis(src, a, v)
                except ConfigError as e:
                    raise ConfigError(str(e).replace(f"axes.{a}", f"walkers[{k}].{a}")) from None
                cols_d[a].append(v[0])
        cols = [cols_d[a] for a in names]
    out = {
        a: np.asarray(c, dtype=object if a == "model" else np.float64)
        for a, c in zip(names, cols, strict=True)
    }
    if len(out["force_N"]) == 0:
        raise _err(src, "axes", "the sweep has no walkers")
    return out
