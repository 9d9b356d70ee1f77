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
from pathlib import Path

import numpy as np
import pandas as pd

from kernels import batch
from kernels.backend import Backend
from kernels.layout import HELD_S, NEVER_S, REST_OF_RUN_S
from kernels.params import (
    PARAM_INDEX,
    PI,
    Params,
    Reading,
    load_reading,
    weight_pattern,
    weight_vector,
)
from pipeline import scenario
from pipeline.axes import DEFAULTS, PARAM_PREFIX, POLICY, WEIGHT_PREFIX, policy_of, weight_axis
from pipeline.stages.classify import Thresholds, summarize
from pipeline.stages.config import ConfigError
from pipeline.stages.warmup import run_warmup
from pipeline.tools.calibration import INPUTS, Calibration

KNEE_SETTLE_S = 2.0  # s, a knee case's statistics start this long after its onset


SEED = Params()


def _commands(cal: Calibration) -> bool:
    """The calibration's φ_c policy commands φ_c from the body (the unpushed walker runs it
    too, from the first onset)."""
    return policy_of({POLICY.column: cal.phi_c_policy}).commands


def _base_value(base, name: str) -> float:
    """The base reading's value of a freedom: a parameter or a connection's weight."""
    if name.startswith(WEIGHT_PREFIX):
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
    steady_onset = onsets[0] if _commands(cal) else NEVER_S
    cases = [(None, steady_onset)] + [(c, t) for c in cal.pushes for t in onsets]
    k = len(cases)
    cols, onset, t_stat = _case_walkers(cal, base, values, cases, steady_onset)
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
    speed = np.nan_to_num(walk["mean_speed_mps"], nan=0.0)
    alt = walk["n_same_leg"] / np.maximum(walk["n_steps"], 1)
    cv = np.nan_to_num(walk["step_period_cv"], nan=1.0)
    fell = 1.0 - survive[:, 0]
    walking_score = _walking_score(cal, base, walk, speed, alt, cv, fell, v_ref, step_ref)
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


def _case_walkers(
    cal: Calibration, base: Reading, values: np.ndarray, cases: list, steady_onset: float
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Every candidate x case as a walker's axis values (`pipeline.scenario`), with its
    onset (s) and the time its statistics start (s)."""
    n_c, k = values.shape[0], len(cases)
    row: dict = {}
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
    t_stat = np.where(is_knee | late, onset + KNEE_SETTLE_S, cal.t_stat_s)
    return scenario.walker_columns(row, n_c * k), onset, t_stat


def _walking_score(
    cal: Calibration,
    base: Reading,
    walk: dict,
    speed: np.ndarray,
    alt: np.ndarray,
    cv: np.ndarray,
    fell: np.ndarray,
    v_ref: float,
    step_ref: float,
) -> np.ndarray:
    """The unpushed walker's penalty: a fall (10), speed and step period outside their
    ranges, same-leg steps, the step period's spread (5, capped), the knee at BSP away from
    phi_c (capped at 5), and with `steady_tol` the gait away from the reading's own."""
    lo, hi = cal.speed_range
    speed_pen = np.maximum(lo - speed, 0) + np.maximum(speed - hi, 0)
    step_s = np.nan_to_num(walk["step_period_s"], nan=0.0)
    step_pen = 5 * (
        np.maximum(cal.step_range[0] - step_s, 0) + np.maximum(step_s - cal.step_range[1], 0)
    )
    knee = np.abs(np.nan_to_num(walk["knee_at_bsp_mean_rad"], nan=1.0) - base.params.phi_normal) / (
        0.02 * PI
    )
    score = (
        10 * fell
        + speed_pen
        + step_pen
        + alt
        + 5 * np.minimum(cv, 1)
        + cal.knee_weight * np.minimum(knee, 5)
    )
    if cal.steady_tol > 0:  # the unpushed gait stays the reading's own
        n_c = len(speed)
        dv = np.abs(speed / v_ref - 1.0) if v_ref > 0 else np.zeros(n_c)
        ds = np.abs(step_s / step_ref - 1.0) if (step_ref > 0) else np.zeros(n_c)
        score = (
            score
            + (np.maximum(dv - cal.steady_tol, 0) + np.maximum(ds - cal.steady_tol, 0))
            / cal.steady_tol
        )
    return score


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
    # deferred: loads PIL, cma, matplotlib, scipy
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
    if _commands(cal) or cal.steady_tol > 0:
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
