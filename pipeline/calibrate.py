"""`flexwalk calibrate`: search model readings with CMA-ES on the batched kernel.

A calibration file (configs/calibrate/*.toml) declares the base reading, the uncertain
parameters with bounds, and the fitness. Each generation, pycma's ask/tell proposes
`population` candidates; each candidate becomes several walkers (one unperturbed, plus one
per declared push condition) evaluated together in one kernel call.

Walking fitness (lower is better): 10 x (fraction of the run not survived) + distance of the
speed from `speed_range` (m/s) + 5 x distance of the step period from `step_range` (s)
+ 5 x fraction of same-leg touchdowns + 5 x step-period CV + |knee at BSP - phi_c| / 0.02 pi;
then each push case adds its weight when it fails, and the closeness penalty is added.
(The shipped calibrated readings were found before the step-range term existed and with a
weight of 1 on same-leg touchdowns; their steps are 0.28-0.32 s and strictly alternating.)

Search space: x_k = log(value_k / base_k), bounded by log(min/base)..log(max/base); the
closeness penalty is the summed |log(value / printed seed value)|, so staying near the seed
is rewarded explicitly. Fitness is minimized; its components are written per candidate to
``candidates.parquet``.
"""

from __future__ import annotations

import time
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from kernels import batch
from kernels.params import PARAM_INDEX, PI, Params, Reading, load_reading

from .classify import summarize
from .config import ConfigError, parse_angle


@dataclass(frozen=True)
class PushCase:
    force_N: float
    phi_m_rad: float
    weight: float = 1.0
    expect: str = "survive"  # or "fall": the case scores when the walker falls
    duration_s: float = 0.5
    window_s: float = 2.0


@dataclass(frozen=True)
class Calibration:
    path: str
    model: str
    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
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
    src = str(path)
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"{src}: file not found") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{src}: invalid TOML: {e}") from None
    c = data.get("calibrate", {})
    allowed = {f for f in Calibration.__dataclass_fields__} - {
        "path",
        "names",
        "lower",
        "upper",
        "pushes",
    }
    for k in c:
        if k not in allowed:
            raise ConfigError(f"{src}: calibrate.{k}: unknown key")
    params = data.get("param", [])
    if not params:
        raise ConfigError(f"{src}: param: at least one [[param]] with name, min, max is needed")
    names, lo, hi = [], [], []
    for k, p in enumerate(params):
        if set(p) != {"name", "min", "max"}:
            raise ConfigError(f"{src}: param[{k}]: needs exactly name, min, max")
        if p["name"] not in PARAM_INDEX:
            raise ConfigError(f"{src}: param[{k}].name: unknown parameter {p['name']!r}")
        if not (0 < p["min"] < p["max"]):
            raise ConfigError(f"{src}: param[{k}]: need 0 < min < max")
        names.append(p["name"])
        lo.append(float(p["min"]))
        hi.append(float(p["max"]))
    pushes = []
    for k, p in enumerate(data.get("push", [])):
        try:
            pushes.append(
                PushCase(
                    force_N=float(p["force_N"]),
                    phi_m_rad=parse_angle(p.get("phi_m", p.get("phi_m_over_pi", 0.05) * PI)),
                    weight=float(p.get("weight", 1.0)),
                    expect=str(p.get("expect", "survive")),
                )
            )
        except (KeyError, ValueError) as e:
            raise ConfigError(f"{src}: push[{k}]: {e}") from None
        if pushes[-1].expect not in ("survive", "fall"):
            raise ConfigError(f"{src}: push[{k}].expect: must be 'survive' or 'fall'")
    kw = dict(c)
    for key in ("speed_range", "step_range", "push_onsets_s"):
        if key in kw:
            kw[key] = tuple(float(x) for x in kw[key])
    return Calibration(
        path=src, names=tuple(names), lower=np.array(lo), upper=np.array(hi),
        pushes=tuple(pushes), **kw,
    )  # fmt: skip


SEED = Params()


def closeness(values: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """Summed |log(value / printed value)| over `names` (parameters printed as 0 are skipped)."""
    total = np.zeros(values.shape[0])
    for k, n in enumerate(names):
        ref = getattr(SEED, n)
        if ref > 0:
            total += np.abs(np.log(values[:, k] / ref))
    return total


def evaluate(cal: Calibration, base: Reading, values: np.ndarray, backend) -> pd.DataFrame:
    """Score candidates (rows of parameter values for `cal.names`); lower fitness is better."""
    n_c = values.shape[0]
    onsets = cal.push_onsets_s or (cal.push_onset_s,)
    cases = [(None, 1e9)] + [(c, t) for c in cal.pushes for t in onsets]
    k = len(cases)
    prm = batch.param_rows(base, n_c * k)
    for j, name in enumerate(cal.names):
        prm[:, PARAM_INDEX[name]] = np.repeat(values[:, j], k)
    force = np.tile([0.0 if c is None else c.force_N for c, _ in cases], n_c)
    phim = np.tile([base.params.phi_normal if c is None else c.phi_m_rad for c, _ in cases], n_c)
    onset = np.tile([t for _, t in cases], n_c)
    e = batch.exp_rows(
        n_c * k, force=force, onset=onset, duration=0.5, phi_m=phim, window=2.0, t_stat=cal.t_stat_s
    )
    s, d = batch.initial(base, n_c * k)
    n_steps = int(round(cal.t_end_s / cal.dt_s))
    s, d, _ = backend.simulate(base, s, prm, e, d, n_steps, cal.dt_s, h_fall=0.5)
    m = summarize(s, d, base.params)
    survive = np.where(
        m["fallen"] | m["diverged"], np.nan_to_num(m["t_fall_s"], nan=0.0), cal.t_end_s
    )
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
    for j, (c, _) in enumerate(cases[1:]):
        ok = survive[:, j + 1] if c.expect == "survive" else 1.0 - survive[:, j + 1]
        push_score += c.weight * (1.0 - ok) / len(onsets)
    close = closeness(values, cal.names)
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


def run_calibration(
    cal: Calibration,
    backend,
    out: str | None = None,
    quiet: bool = False,
    generations: int | None = None,
) -> dict:
    """Run CMA-ES; write candidates.parquet and best.toml into `out`. Returns the best."""
    import cma

    base = load_reading(cal.model)
    x_base = np.array([getattr(base.params, n) for n in cal.names])
    lo = np.log(cal.lower / x_base)
    hi = np.log(cal.upper / x_base)
    if np.any(lo > 0) or np.any(hi < 0):
        raise ConfigError(f"{cal.path}: param: the base reading's values must lie within min..max")
    es = cma.CMAEvolutionStrategy(
        np.zeros(len(cal.names)), cal.sigma0,
        {"bounds": [list(lo), list(hi)], "popsize": cal.population, "seed": cal.seed,
         "verbose": -9},
    )  # fmt: skip
    rows = []
    t0 = time.perf_counter()
    base_score = evaluate(cal, base, x_base[None, :], backend)
    base_score["generation"] = -1
    rows.append(base_score)
    for g in range(generations or cal.generations):
        xs = es.ask()
        vals = x_base[None, :] * np.exp(np.array(xs))
        df = evaluate(cal, base, vals, backend)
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
    lines += [f"{n} = {best[n]!r}" for n in cal.names]
    (out_dir / "best.toml").write_text("\n".join(lines) + "\n")
    return res


def best_reading(base: Reading, best: dict) -> Reading:
    """`base` with the parameters of a calibration result."""
    kw = {k: v for k, v in best.items() if k in PARAM_INDEX}
    return replace(base, params=replace(base.params, **kw))
