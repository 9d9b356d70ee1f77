"""`flexwalk sensitivity CONFIG`: which of a reading's constants its gait and its robustness
hang on (Morris screening, Sobol' indices; `pipeline.analysis.sensitivity`).

A config's ``[sensitivity]`` table names the reading, the method and its sample size, the
factors (``params.*`` and ``weights.*``, each ``"±10 %"`` of the reading's value or
``[low, high]``; ``all = "±10 %"`` for every non-zero constant of the reading), the paper's
push conditions (their forces, N, near each condition's f50 where P(walk) is most
sensitive) and the onset phases; ``[settings]`` the sweep's. Every sample point is a reading
of its own (``OUT/readings/pNNNN.toml``, the base reading with its factor values), so that it
warms up with its own constants: its gait and its onset phases are its own, before any push.
A point that does not walk is recorded as such (walks = 0, its other outputs NaN;
`pipeline.analysis.sensitivity` says how each method treats it). The points that walk run in
one sweep (``OUT/dataset``: its progress bar, its resume), then ``OUT/outputs.csv`` (one row
a point), ``OUT/sensitivity.csv`` (one row an output and factor) and
``OUT/sensitivity.png``.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from kernels.params import DEFAULT_READING, Params, Reading, load_reading
from kernels.validate import InputError, load_toml, table
from pipeline.analysis.adaptive import AdaptiveSettings
from pipeline.analysis.sensitivity import METHODS, Design, indices, sample
from pipeline.axes import PARAM_PREFIX, WEIGHT_PREFIX, get_axis
from pipeline.scenario import own_values
from pipeline.stages.config import Settings, config_from_dict
from pipeline.tools import sensitivity_outputs as so
from pipeline.tools.sensitivity_outputs import CONDITIONS, DEFAULT_OUTPUTS, MODEL, OUTPUTS


@dataclass(frozen=True)
class SensitivityConfig:
    path: str
    name: str
    model: str
    design: Design
    phases: int  # onset phases per condition
    forces: tuple[float, ...]  # N, one per `CONDITIONS` row
    outputs: tuple[str, ...]
    settings: Settings
    search: dict  # the f50 outputs' adaptive search: max_N (N) and `AdaptiveSettings` fields


def _err(src: str, field: str, msg: str) -> InputError:
    return InputError(f"{src}: [sensitivity] {field}: {msg}")


def _range(src: str, factor: str, spec, base: float) -> tuple[float, float]:
    """(low, high) of `factor` from "±r %" of its reading's value `base`, or [lo, hi]."""
    name = f"factors.{factor}"  # the field, in messages
    if isinstance(spec, str):
        t = spec.replace(" ", "").replace("+-", "±")
        if not (t.startswith("±") and t.endswith("%")):
            raise _err(src, name, f'a range is "±r %" or [low, high], got {spec!r}')
        try:
            r = float(t[1:-1]) / 100.0
        except ValueError:
            raise _err(src, name, f'a range is "±r %" or [low, high], got {spec!r}') from None
        if not 0 < r < 1:
            raise _err(src, name, f"a relative range must be within (0, 100) %, got {spec!r}")
        if base == 0 or not math.isfinite(base):
            raise _err(src, name, f"the reading's value is {base:g}: give [low, high] instead")
        lo, hi = sorted((base * (1 - r), base * (1 + r)))
    elif (
        isinstance(spec, list) and len(spec) == 2 and all(isinstance(v, int | float) for v in spec)
    ):
        lo, hi = float(spec[0]), float(spec[1])
        if not lo < hi:
            raise _err(src, name, f"[low, high] needs low < high, got {spec}")
    else:
        raise _err(src, name, f'a range is "±r %" or [low, high], got {spec!r}')
    a = get_axis(factor)
    for v in (lo, hi):
        problem = a.check(v)
        if problem:
            raise _err(src, name, f"{v:g} {problem}")
    return lo, hi


# not the model's constants: the environment's gravity and the touchdown detector's debounce
NOT_MODEL = ("grav", "td_min_air", "td_min_interval")


def live_constants(reading: Reading) -> list[str]:
    """Every non-zero, finite constant of `reading`: its ``params.*`` (the kernel's, whole
    numbers, switches and `NOT_MODEL` left out) and the weights of its network."""
    names = [
        f"{PARAM_PREFIX}{f.name}"
        for f in fields(Params)
        if isinstance(getattr(reading.params, f.name), float) and f.name not in NOT_MODEL
    ]
    # deferred: loads the network's weight table
    from kernels.params import weight_pattern, weight_vector

    pattern = weight_pattern(reading.weights)
    w = weight_vector(reading.weights, pattern)
    names += [f"{WEIGHT_PREFIX}{i}->{j}" for (i, j), v in zip(pattern, w, strict=True) if v]
    vals = own_values(reading, names)
    return [n for n in names if n in vals and vals[n][0] != 0 and math.isfinite(vals[n][0])]


def load_sensitivity(path: str | Path) -> SensitivityConfig:
    """Read and check a sensitivity config; InputError naming the file and field."""
    src = str(path)
    _, data = load_toml(path, InputError)
    sec = table(src, data, "sensitivity", InputError)
    model = str(sec.get(MODEL.name, DEFAULT_READING))
    reading = load_reading(model)
    method = sec.get("method", "morris")
    if method not in METHODS:
        raise _err(src, "method", f"must be one of {list(METHODS)}, got {method!r}")
    spec = dict(sec.get("factors", {}))
    if not spec:
        raise _err(src, "factors", "name at least one params.* or weights.* factor")
    if "all" in spec:
        every = spec.pop("all")
        spec = {**{n: every for n in live_constants(reading)}, **spec}
    for n in spec:
        if not n.startswith((PARAM_PREFIX, WEIGHT_PREFIX)):
            raise _err(src, f"factors.{n}", "a factor is a params.* or weights.* name")
        try:
            get_axis(n)
        except KeyError as e:
            raise _err(src, f"factors.{n}", str(e)) from None
    base = own_values(reading, list(spec))
    bounds = tuple(_range(src, n, spec[n], float(base[n][0])) for n in spec)
    samples = int(sec.get("samples", 10))
    if samples < 2:
        raise _err(src, "samples", f"at least 2, got {samples}")
    forces = dict(sec.get("forces", {}))
    unknown = set(forces) - {c[0] for c in CONDITIONS}
    if unknown:
        raise _err(
            src,
            "forces",
            f"unknown condition {sorted(unknown)[0]!r}; the conditions "
            f"are {[c[0] for c in CONDITIONS]}",
        )
    outputs = tuple(sec.get("outputs", DEFAULT_OUTPUTS))
    bad = [o for o in outputs if o not in OUTPUTS]
    if bad:
        raise _err(src, "outputs", f"unknown output {bad[0]!r}; the outputs are {list(OUTPUTS)}")
    st = config_from_dict({"settings": dict(data.get("settings", {}))}, src).settings
    design = Design(
        tuple(spec), bounds, method, samples, int(sec.get("levels", 4)), int(sec.get("seed", 1))
    )
    return SensitivityConfig(
        src,
        str(sec.get("name", Path(src).stem)),
        model,
        design,
        int(sec.get("phases", 8)),
        tuple(float(forces.get(c[0], c[3])) for c in CONDITIONS),
        outputs,
        st,
        _search(src, sec.get("search", {})),
    )


# the f50 outputs' search (N): forces up to max_N; each condition's f50 to within +-2 N, or to
# what its spread over the onset phases allows (`analysis.adaptive.converged`)
SEARCH = {"max_N": 300.0, "target_halfwidth_N": 2.0, "max_rounds": 12}


def _search(src: str, spec) -> dict:
    """The ``[sensitivity.search]`` table over `SEARCH`: max_N and `AdaptiveSettings` keys."""
    if not isinstance(spec, dict):
        raise _err(src, "search", f"must be a table, got {spec!r}")
    known = {"max_N"} | {f.name for f in fields(AdaptiveSettings)}
    out = dict(SEARCH)
    for k, v in spec.items():
        if k not in known:
            raise _err(src, f"search.{k}", f"unknown key; the keys are {sorted(known)}")
        if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
            raise _err(src, f"search.{k}", f"must be a positive number, got {v!r}")
        if k != "max_N" and isinstance(getattr(AdaptiveSettings, k), int) and v != int(v):
            raise _err(src, f"search.{k}", f"must be a whole number, got {v!r}")
        out[k] = v
    return out


def gait_start(cfg: SensitivityConfig, backend) -> dict:
    """The base reading's gait at leg A's touchdown, as a reading's [start] table (posture,
    hip speed, neuron states): each point starts its own warm-up there, on its own constants,
    not from standing (a standing start with every constant moved falls where the gait it
    should converge to walks)."""
    # deferred: loads the warm-up (Taichi kernels)
    from kernels.blocks.biped import BIPED
    from kernels.layout import N_NEURON, PackedView
    from pipeline.stages.warmup import run_warmup

    st = cfg.settings
    w = run_warmup(load_reading(cfg.model), backend, st.dt_s, st.warmup_s, 0.5)
    v = PackedView(w.snapshots[:1])
    return {
        **{k: float(v[k][0]) for k in BIPED.joint_coords},
        "vx": float(v.hip_vx[0]),
        "u": [float(v[f"u{k}"][0]) for k in range(1, N_NEURON + 1)],
        "v": [float(v[f"v{k}"][0]) for k in range(1, N_NEURON + 1)],
        "neurons": "given",
    }


def _point_reading(out: Path, cfg: SensitivityConfig, i: int, x: np.ndarray, start: dict) -> Path:
    """Write sample point `i` (factor values `x`) as a reading on top of the base one,
    starting from the base reading's gait (`gait_start`)."""
    params = {
        n[len(PARAM_PREFIX) :]: v
        for n, v in zip(cfg.design.names, x, strict=True)
        if n.startswith(PARAM_PREFIX)
    }
    weights = {
        n[len(WEIGHT_PREFIX) :]: v
        for n, v in zip(cfg.design.names, x, strict=True)
        if n.startswith(WEIGHT_PREFIX)
    }
    lines = [
        f'base = "{cfg.model}"',
        f'name = "{cfg.name}-p{i:04d}"',
        f'description = "sensitivity point {i} of {cfg.name}"',
        "",
        "[params]",
    ]
    lines += [f"{k} = {float(v)!r}" for k, v in params.items()] + ["", "[weights]"]
    lines += [f'"{k}" = {float(v)!r}' for k, v in weights.items()] + ["", "[start]"]
    lines += [
        f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in start.items()
    ]
    p = out / "readings" / f"p{i:04d}.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def _walks(paths: list[Path], cfg: SensitivityConfig, backend, quiet: bool) -> np.ndarray:
    """Whether each point's reading warms up to a steady gait."""
    # deferred: loads the warm-up (Taichi kernels)
    from pipeline.stages.warmup import WarmupError, run_warmup

    ok = np.zeros(len(paths), dtype=bool)
    st = cfg.settings
    for i, p in enumerate(paths):
        try:
            run_warmup(load_reading(str(p)), backend, st.dt_s, st.warmup_s, 0.5)
            ok[i] = True
        except WarmupError:
            if not quiet:
                print(f"{cfg.name}: point {i} does not walk ({p.name})", file=sys.stderr)
    return ok


def _settings(cfg: SensitivityConfig) -> dict:
    return {k: v for k, v in cfg.settings.__dict__.items() if k != "output"}


def point_outputs(
    frames: dict[str, pd.DataFrame], paths: list[Path], walks: np.ndarray, cfg: SensitivityConfig
) -> pd.DataFrame:
    """One row per sample point: every output (`OUTPUTS`) the sweeps measured, from the fixed-force sweep's rows
    (``frames["fixed"]``) and the search's (``frames["search"]``); a point that does not
    walk has walks 0 and the rest NaN (a gait or robustness output measures where there is a
    gait to perturb; whether there is one is `walks`)."""
    out = pd.DataFrame(index=range(len(paths)), columns=list(OUTPUTS), dtype=float)
    out["walks"] = 0.0
    if "fixed" in frames:
        so.gait_and_p_walk(out, frames["fixed"], paths, cfg.forces)
    if "search" in frames:
        so.f50_and_rescue(out, frames["search"], paths)
    out.loc[out.walks == 0, list(OUTPUTS[1:])] = np.nan
    return out


def _measure(cfg, out: Path, live: list[Path], backend, quiet: bool, execution) -> dict:
    """Run the sweeps the outputs need: the fixed-force one (OUT/dataset, `execution`'s
    workers or Dask) and, for f50 and the rescue, the adaptive search (OUT/search, in this
    process: a round's forces depend on the last round's outcomes). Returns their rows."""
    # deferred: loads the sweep (Taichi kernels)
    from pipeline.stages.adaptive import run_adaptive
    from pipeline.stages.sweep import run_sweep

    frames: dict[str, pd.DataFrame] = {}
    if not live:
        return frames
    models = [str(p) for p in live]
    fixed = so.fixed_sweep(cfg.name, cfg.path, _settings(cfg), models, cfg.forces, cfg.phases)
    run_sweep(fixed, out / "dataset", backend, quiet=quiet, **execution)
    frames["fixed"] = pd.read_parquet(out / "dataset")
    if set(cfg.outputs) & set(so.SEARCHED):
        search = so.search_sweep(cfg.name, cfg.path, _settings(cfg), models, cfg.phases, cfg.search)
        run_adaptive(search, out / "search", backend, quiet=quiet)
        frames["search"] = pd.read_parquet(out / "search")
    return frames


def run_sensitivity(
    cfg: SensitivityConfig, out: str | Path, backend, quiet: bool = True, **execution
) -> pd.DataFrame:
    """Sample, warm up, sweep, analyse: writes OUT/points.csv, readings/, dataset/ (and
    search/ for the f50 outputs), outputs.csv, sensitivity.csv, sensitivity.png and
    index.html; returns the indices. Run again into the same OUT it resumes the sweeps (the
    same sample: the design is deterministic). `execution`: the fixed-force sweep's own
    options (workers, executor, scheduler, threads: a Dask cluster runs the points' walkers
    as it runs any sweep's)."""
    out = Path(out)
    (out / "readings").mkdir(parents=True, exist_ok=True)
    x = sample(cfg.design)
    pd.DataFrame(x, columns=list(cfg.design.names)).rename_axis("point").to_csv(out / "points.csv")
    start = gait_start(cfg, backend)
    paths = [_point_reading(out, cfg, i, row, start) for i, row in enumerate(x)]
    if not quiet:
        print(
            f"{cfg.name}: {cfg.design.method}, {len(cfg.design.names)} factors, "
            f"{len(x)} points: warm-ups",
            file=sys.stderr,
        )
    walks = _walks(paths, cfg, backend, quiet)
    live = [p for p, w in zip(paths, walks, strict=True) if w]
    y = point_outputs(_measure(cfg, out, live, backend, quiet, execution), paths, walks, cfg)
    if so.FLOQUET in cfg.outputs:
        so.floquet(y, paths, y.walks.to_numpy() > 0, backend, cfg.settings.dt_s)
    y = y[list(cfg.outputs)]
    y.rename_axis("point").to_csv(out / "outputs.csv")
    res = indices(cfg.design, x, y)
    res.to_csv(out / "sensitivity.csv", index=False)
    # deferred: loads matplotlib (the study's figure and page)
    from pipeline.tools.sensitivity_page import figure, page

    figure(res, out / "sensitivity.png", cfg)
    (out / "index.html").write_text(page(res, cfg, y))
    return res


__all__ = [
    "CONDITIONS",
    "OUTPUTS",
    "SensitivityConfig",
    "live_constants",
    "load_sensitivity",
    "run_sensitivity",
]
