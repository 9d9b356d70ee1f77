"""`flexwalk calibrate`: search model readings with CMA-ES on the batched kernel.

A calibration file (configs/calibrate/*.toml) declares the base reading, the uncertain
parameters with bounds, and the fitness. Each generation, pycma's ask/tell proposes
`population` candidates; each candidate becomes several walkers (one unperturbed, plus one
per declared push condition) evaluated together in one kernel call.

Walking fitness (lower is better): 10 x (fraction of the run not survived) + distance of the
speed from `speed_range` (m/s) + 5 x distance of the step period from `step_range` (s)
+ 1 x fraction of same-leg touchdowns + 5 x step-period CV (capped at 1)
+ `knee_weight` x |knee at BSP - phi_c| / 0.02 pi (capped at 5); then each push case adds
its weight when it fails, averaged over the onsets ("survive": by the fraction of the time
after its onset that it did not walk; "fall": when it walked to the end), and
`closeness_weight` x the closeness penalty is added. (The shipped calibrated readings were
found before the step-range term existed, and with push cases scored by the fraction of
the whole run survived; their steps are 0.28-0.32 s and strictly alternating.)

Push cases (`[[push]]`: force_N, phi_m or phi_m_over_pi, weight, expect) score "survive" or
"fall" per onset, or "knee": no push, phi_m switched at onset and held, scored by the knee
at BSP's distance to it in units of 0.01 pi (capped at 5).

Search space: x_k = log(value_k / base_k), bounded by log(min/base)..log(max/base), or for a
`[[param]]` with ``scale = "linear"`` (signed values such as tonic inputs) x_k =
(value_k - base_k) / (max - min); the closeness penalty is the summed |log(value / printed seed value)|, so staying near the seed
is rewarded explicitly. Fitness is minimized; its components are written per candidate to
``candidates.parquet``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import pandas as pd

from kernels import batch
from kernels.backend import Backend
from kernels.layout import HELD_S, NEVER_S, REST_OF_RUN_S
from kernels.params import (
    DEFAULT_READING,
    PARAM_INDEX,
    PI,
    Params,
    Reading,
    ReadingError,
    load_reading,
)
from kernels.validate import bounded, err, known_keys, load_toml, number, string, table
from pipeline import scenario
from pipeline.axes import AXES, AXIS, DEFAULTS, PARAM_PREFIX, WEIGHT_PREFIX, weight_axis
from pipeline.stages.classify import Thresholds, summarize
from pipeline.stages.config import ConfigError, parse_angle
from pipeline.stages.warmup import run_warmup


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
    # "window" (the paper's phi_m window) or "speed": every walker runs the speed policy
    # from its onset, v_ref the base reading's steady speed (its warm-up)
    phi_c_policy: str = "window"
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
    c = table(src, data, "calibrate", ConfigError)
    scalars = {f.name: f for f in fields(Calibration)}
    allowed = set(scalars) - {"path", "names", "lower", "upper", "pushes", "scales", "starts"}
    known_keys(src, "calibrate", c, allowed, ConfigError)
    kw: dict = {}
    for k, v in c.items():
        default = getattr(Calibration("", "", (), np.zeros(0), np.zeros(0)), k)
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
                raise err(
                    src,
                    where,
                    f"must be {'> 0' if k in _POSITIVE else '>= 0'}, got {v!r}",
                    ConfigError,
                )
            kw[k] = int(x) if isinstance(default, int) else x
    try:
        load_reading(kw.get("model", DEFAULT_READING))
    except ReadingError as e:
        raise ConfigError(str(e)) from None
    params = data.get("param", [])
    if not isinstance(params, list) or not params:
        raise ConfigError(f"{src}: param: at least one [[param]] with name, min, max is needed")
    if kw.get("phi_c_policy", "window") not in ("window", "speed"):
        raise ConfigError(f"{src}: calibrate.phi_c_policy: must be 'window' or 'speed'")
    names, lo, hi, scales, starts = [], [], [], [], []
    for k, p in enumerate(params):
        if (
            not isinstance(p, dict)
            or not {"name", "min", "max"} <= set(p)
            or not set(p) <= {"name", "min", "max", "scale", "start"}
        ):
            raise ConfigError(
                f"{src}: param[{k}]: needs name, min, max (and optionally scale, start)"
            )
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
        scales.append(scale)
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
        starts.append(math.nan if x0 is None else x0)
        names.append(p["name"])
        lo.append(a)
        hi.append(b)
    pushes = []
    for k, p in enumerate(data.get("push", [])):
        if not isinstance(p, dict):
            raise ConfigError(f"{src}: push[{k}]: must be a table")
        known_keys(
            src,
            f"push[{k}]",
            p,
            {"force_N", "phi_m", "phi_m_over_pi", "weight", "expect"},
            ConfigError,
        )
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
        pushes.append(
            PushCase(
                force_N=number(src, f"push[{k}].force_N", p["force_N"], cls=ConfigError),
                phi_m_rad=phim,
                weight=number(src, f"push[{k}].weight", p.get("weight", 1.0), cls=ConfigError),
                expect=expect,
            )
        )
    return Calibration(
        path=src,
        names=tuple(names),
        lower=np.array(lo),
        upper=np.array(hi),
        scales=tuple(scales),
        starts=tuple(starts),
        pushes=tuple(pushes),
        **kw,
    )


_POSITIVE = {"population", "generations", "t_end_s", "dt_s", "sigma0"}
# experiment inputs a calibration may search besides model parameters: the controller's axes
INPUTS = tuple(a.name for a in AXES if a.controller)
KNEE_SETTLE_S = 2.0  # s, a knee case's statistics start this long after its onset


SEED = Params()


def _base_value(base, name: str) -> float:
    """The base reading's value of a freedom: a parameter or a connection's weight."""
    if name.startswith(WEIGHT_PREFIX):
        from kernels.params import weight_pattern, weight_vector

        pattern = weight_pattern(base.weights)
        ij = weight_axis(name[len(WEIGHT_PREFIX) :]).weight
        return float(weight_vector(base.weights, pattern)[pattern.index(ij)])
    return float(getattr(base.params, name))


def closeness(values: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """Summed |log(value / printed value)| over `names` (parameters printed as 0 are skipped)."""
    total = np.zeros(values.shape[0])
    for k, n in enumerate(names):
        if n not in PARAM_INDEX:  # a controller input, not part of the model
            continue
        ref = getattr(SEED, n)
        if ref > 0:
            total += np.abs(np.log(np.maximum(values[:, k] / ref, 1e-6)))  # sign flip: 13.8
    return total


def evaluate(
    cal: Calibration,
    base: Reading,
    values: np.ndarray,
    backend: Backend,
    v_ref: float = 0.0,
    step_ref: float = 0.0,
) -> pd.DataFrame:
    """Score candidates (rows of parameter values for `cal.names`); lower fitness is better.
    `v_ref` (m/s) and `step_ref` (s): the base reading's steady speed and step period, the
    speed policy's reference and the `steady_tol` term's. Under the speed policy the
    unpushed walker runs it too, from the first onset, and is measured from 2 s after."""
    n_c = values.shape[0]
    onsets = cal.push_onsets_s or (cal.push_onset_s,)
    steady_onset = onsets[0] if cal.phi_c_policy == "speed" else NEVER_S
    cases = [(None, steady_onset)] + [(c, t) for c in cal.pushes for t in onsets]
    k = len(cases)
    row: dict = {}  # the candidates' walkers as axis values (`pipeline.scenario`)
    for j, name in enumerate(cal.names):
        key = name if name in INPUTS or name.startswith(WEIGHT_PREFIX) else f"{PARAM_PREFIX}{name}"
        row[key] = np.repeat(values[:, j], k)
    force = np.tile([0.0 if c is None else c.force_N for c, _ in cases], n_c)
    phim = np.tile([base.params.phi_normal if c is None else c.phi_m_rad for c, _ in cases], n_c)
    onset = np.tile([t for _, t in cases], n_c)
    is_knee = np.tile([c is not None and c.expect == "knee" for c, _ in cases], n_c)
    # the unpushed walker under the speed policy: measured from 2 s after the policy starts
    late = np.tile([c is None and steady_onset < HELD_S for c, _ in cases], n_c)
    row.update(
        force_N=np.where(is_knee, 0.0, force),
        phi_m=phim,
        window_s=np.where(is_knee, REST_OF_RUN_S, DEFAULTS["window_s"]),
        phi_c_policy=cal.phi_c_policy,
    )
    cols = scenario.walker_columns(row, n_c * k)
    t_stat = np.where(is_knee | late, onset + KNEE_SETTLE_S, cal.t_stat_s)
    prm, e = scenario.kernel_inputs(base, cols, onset, v_steady=v_ref, t_stat=t_stat)
    s, d = batch.initial(base, n_c * k)
    n_steps = int(round(cal.t_end_s / cal.dt_s))
    s, d, _ = backend.simulate(base, s, prm, e, d, n_steps, cal.dt_s, h_fall=Thresholds().h_fall_m)
    m = summarize(s, d, prm)
    survive = np.where(
        m["fallen"] | m["diverged"], np.nan_to_num(m["t_fall_s"], nan=0.0), cal.t_end_s
    )
    fell_any = (np.asarray(m["fallen"]) | np.asarray(m["diverged"])).reshape(n_c, k)
    # the fraction of the time after its onset that a case survived (0 if it fell at once)
    after = np.clip((survive - onset) / np.maximum(cal.t_end_s - onset, 1e-9), 0.0, 1.0)
    after = after.reshape(n_c, k)
    survive = (survive / cal.t_end_s).reshape(n_c, k)
    walk = {key: np.asarray(v).reshape(n_c, k)[:, 0] for key, v in m.items()}
    lo, hi = cal.speed_range
    speed = np.nan_to_num(walk["mean_speed_mps"], nan=0.0)
    speed_pen = np.maximum(lo - speed, 0) + np.maximum(speed - hi, 0)
    alt = walk["n_same_leg"] / np.maximum(walk["n_steps"], 1)
    step_s = np.nan_to_num(walk["step_period_s"], nan=0.0)
    step_pen = 5 * (
        np.maximum(cal.step_range[0] - step_s, 0) + np.maximum(step_s - cal.step_range[1], 0)
    )
    cv = np.nan_to_num(walk["step_period_cv"], nan=1.0)
    knee = np.abs(np.nan_to_num(walk["knee_at_bsp_mean_rad"], nan=1.0) - base.params.phi_normal) / (
        0.02 * PI
    )
    fell = 1.0 - survive[:, 0]
    walking_score = (
        10 * fell
        + speed_pen
        + step_pen
        + alt
        + 5 * np.minimum(cv, 1)
        + cal.knee_weight * np.minimum(knee, 5)
    )
    push_score = np.zeros(n_c)
    knee_all = np.asarray(m["knee_at_bsp_mean_rad"]).reshape(n_c, k)
    for j, (c, _) in enumerate(cases[1:]):
        assert c is not None, "every case after the steady one is a push"
        if c.expect == "knee":
            off = np.abs(np.nan_to_num(knee_all[:, j + 1], nan=1.0) - c.phi_m_rad) / (0.01 * PI)
            bad = np.minimum(off, 5.0) + 10 * (1.0 - survive[:, j + 1])
        elif c.expect == "survive":  # graded: how long after the onset it kept walking
            bad = 1.0 - after[:, j + 1]
        else:  # "fall": whether it fell after all
            bad = 1.0 - fell_any[:, j + 1]
        push_score += c.weight * bad / len(onsets)
    close = closeness(values, cal.names)
    if cal.steady_tol > 0:  # the unpushed gait stays the reading's own
        dv = np.abs(speed / v_ref - 1.0) if v_ref > 0 else np.zeros(n_c)
        ds = (
            np.abs(np.nan_to_num(walk["step_period_s"], nan=0.0) / step_ref - 1.0)
            if (step_ref > 0)
            else np.zeros(n_c)
        )
        walking_score = (
            walking_score
            + (np.maximum(dv - cal.steady_tol, 0) + np.maximum(ds - cal.steady_tol, 0))
            / cal.steady_tol
        )
    fitness = walking_score + push_score + cal.closeness_weight * close
    df = pd.DataFrame({n: values[:, j] for j, n in enumerate(cal.names)})
    df["fitness"] = fitness
    df["walk_fell"] = fell
    df["speed_mps"] = speed
    df["step_period_s"] = walk["step_period_s"]
    df["step_cv"] = cv
    df["same_leg_frac"] = alt
    df["knee_bsp_over_pi"] = walk["knee_at_bsp_mean_rad"] / PI
    df["push_score"] = push_score
    df["closeness"] = close
    return df


def _coordinates(cal: Calibration, x_base: np.ndarray):
    """(value -> search coordinate, coordinate -> value) per the parameters' scales; the base
    reading sits at x = 0."""
    lin = np.array([s == "linear" for s in (cal.scales or ("log",) * len(cal.names))])
    span = np.where(lin, cal.upper - cal.lower, 1.0)

    def to_x(v: np.ndarray) -> np.ndarray:
        ratio = np.divide(v, x_base, out=np.ones_like(v, dtype=float), where=~lin)
        return np.where(lin, (v - x_base) / span, np.log(ratio))

    def to_value(x: np.ndarray) -> np.ndarray:
        return np.where(lin, x_base + x * span, x_base * np.exp(np.where(lin, 0.0, x)))

    return to_x, to_value


def run_calibration(
    cal: Calibration,
    backend: Backend,
    out: str | None = None,
    quiet: bool = False,
    generations: int | None = None,
) -> dict:
    """Run CMA-ES; write candidates.parquet and best.toml into `out`. Returns the best."""
    import cma

    base = load_reading(cal.model)
    starts = cal.starts or (math.nan,) * len(cal.names)
    x_base = np.array(
        [
            _base_value(base, n) if math.isnan(x0) else x0
            for n, x0 in zip(cal.names, starts, strict=True)
        ]
    )
    v_ref = step_ref = 0.0
    if cal.phi_c_policy == "speed" or cal.steady_tol > 0:
        warm = run_warmup(base, backend, cal.dt_s, 10.0, Thresholds().h_fall_m)
        v_ref, step_ref = warm.speed, warm.step_s
    if np.any(x_base < cal.lower) or np.any(x_base > cal.upper):
        raise ConfigError(f"{cal.path}: param: the base reading's values must lie within min..max")
    to_x, to_value = _coordinates(cal, x_base)
    lo, hi = to_x(cal.lower), to_x(cal.upper)
    es = cma.CMAEvolutionStrategy(
        np.zeros(len(cal.names)),
        cal.sigma0,
        {
            "bounds": [list(lo), list(hi)],
            "popsize": cal.population,
            "seed": cal.seed,
            "verbose": -9,
        },
    )
    rows = []
    t0 = time.perf_counter()
    base_score = evaluate(cal, base, x_base[None, :], backend, v_ref, step_ref)
    base_score["generation"] = -1
    rows.append(base_score)
    for g in range(generations or cal.generations):
        xs = es.ask()
        vals = to_value(np.array(xs))
        df = evaluate(cal, base, vals, backend, v_ref, step_ref)
        es.tell(xs, list(df["fitness"]))
        df["generation"] = g
        rows.append(df)
        if not quiet:
            print(f"generation {g}: best {df.fitness.min():.4f}, median {df.fitness.median():.4f}")
    allc = pd.concat(rows, ignore_index=True)
    best = allc.loc[allc.fitness.idxmin()]
    res = {
        "best": {"fitness": float(best.fitness), **{n: float(best[n]) for n in cal.names}},
        "base_fitness": float(base_score.fitness.iloc[0]),
        "wall_s": time.perf_counter() - t0,
    }
    out_dir = Path(out or cal.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    allc.to_parquet(out_dir / "candidates.parquet", index=False)
    lines = [f"# best of {cal.path}: fitness {best.fitness:.4f}", "[params]"]
    lines += [f"{n} = {float(best[n])!r}" for n in cal.names if n in PARAM_INDEX]
    if any(n.startswith(WEIGHT_PREFIX) for n in cal.names):  # a reading's [weights] overrides
        lines += ["", "[weights]"]
        lines += [
            f'"{n[len(WEIGHT_PREFIX) :]}" = {float(best[n])!r}'
            for n in cal.names
            if n.startswith(WEIGHT_PREFIX)
        ]
    if any(n in INPUTS for n in cal.names):  # controller inputs: sweep axes, not the model
        lines += ["", "# the controller inputs (sweep axes, radians and rad per m/s)", "[inputs]"]
        lines += [f"{n} = {float(best[n])!r}" for n in cal.names if n in INPUTS]
    (out_dir / "best.toml").write_text("\n".join(lines) + "\n")
    return res
