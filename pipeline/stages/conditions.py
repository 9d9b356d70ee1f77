"""Each walker's limit cycle: the reading's own, or its condition's (the early exit's
reference and the recovery test's rhythm).

A walker's *condition* is what still acts on it once its transients are over
(`scenario.persistent`): a sustained force, a ramp, a step, an ankle changed for good, its
own parameters or weights, the speed policy, phi_m held for the rest of the run. Walkers
whose condition has the unperturbed walker's kernel inputs share the warm-up's cycle
(`Warmup.section`, bit for bit what the early exit always compared with). Every other
condition gets a cycle of its own, from its own warm-up: walkers of that condition, started
on the reading's cycle at the phases `START_PHASES` with the condition acting from there,
run `SETTLE_S` or `HORIZONS` horizons, whichever is longer; each start's section state is
the mean of its last `N_SECTIONS` leg A touchdown states, if each of them lies within
`CYCLE_TOL` of it, and the condition's is their mean, if every start walked the whole run
and all found the same state (else the condition has no cycle to settle on, and
its walkers run their whole horizon). Random ground has none (`Axis.periodic`). The
condition's step period is its walkers' reference rhythm: a walker under a sustained
perturbation has recovered when it walks its condition's steady gait again.

Conditions are told apart by their kernel inputs, bit for bit (two axis values that give the
same inputs are one condition), and each cycle is computed once per warm-up, backend and
setting (`Warmup.cycle_cache`), so a sweep's chunks share them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from kernels import batch
from kernels.layout import (
    CPG_COORDS,
    EXP,
    HIP_X,
    N_EXP_WALKER,
    SETTLE_COORDS,
    SETTLE_DISC,
    DiscView,
    PackedView,
)
from kernels.params import PI
from pipeline import scenario
from pipeline.axes import AXES, PHASE
from pipeline.stages.warmup import Warmup

COORDS = SETTLE_COORDS + SETTLE_DISC
RESET = next(a.name for a in AXES if a.strategy == "reset")  # the CPG reset's axis
# The controller's own coordinates have no range over a stride (they change only at
# touchdowns); their early-exit scale: phi_cmd in units of 0.1 pi rad (half the walking band
# [phi_b, phi_f] of the shipped readings), the filtered speed in the hip speed's range.
PHI_CMD_SCALE_RAD = 0.1 * PI
BATCH = 16  # condition warm-ups traced at once (each trace is about 4 MB)
SETTLE_S = 30.0  # s, a condition's own warm-up at least (conditions converge more slowly)
# ... and at least this many horizons: a condition's gait can be metastable (one under a
# +40 N tailwind and the speed policy walked 54.7 s, then fell), and a walker retired on a
# gait that falls within its horizon would be a wrong outcome
HORIZONS = 3.0
# the condition is run from these onset phases; every start must walk the whole run and come
# to the same section state (within `CYCLE_TOL`): one attractor, reached from the gait cycle
START_PHASES = (0.0, 0.25, 0.5, 0.75)
# a start that falls within the first of those horizons fell in the transient (tripped on a
# step it met at a bad phase), not off the cycle: it is left out, if two others agree
TRANSIENT = "fell in the transient"
N_SECTIONS = 4  # leg A touchdowns that make a condition's section state (their mean)
# a condition walker is on its cycle when each of its last `N_SECTIONS` touchdown states lies
# within this (the early exit's scaled distance) of their mean: half the default
# early_exit_eps, and independent of it, so the recovery rhythm does not depend on whether
# early exit is on. The touchdown is sampled every dt, so even the unperturbed walker's
# section states scatter by about 0.02 (docs/PERFORMANCE.md, "Every kind on its own cycle").
CYCLE_TOL = 0.025


@dataclass(frozen=True)
class Cycles:
    """Per walker: its cycle's section state and early-exit scales (n, len(COORDS)), its
    step period (s), whether it has a cycle to settle on, its condition's index (0: the
    reading's own cycle), and its cycle's CPG state at leg A's touchdown (n,
    len(CPG_COORDS)): the CPG reset's target, the condition's own (the reading's where the
    condition has none)."""

    ref: np.ndarray
    inv: np.ndarray
    step_s: np.ndarray
    has_cycle: np.ndarray
    condition: np.ndarray
    cpg: np.ndarray


def base_scales(warm: Warmup, speed_policy: bool) -> tuple[np.ndarray, np.ndarray]:
    """(section state, 1 / scale) of the warm-up's own cycle over `COORDS`; the controller's
    coordinates count (scale not 0) only for a speed-policy walker."""
    ref, inv = warm.section()
    v = PackedView(warm.snapshots)
    ctrl_ref = np.array([v.phi_cmd[0], v.v_filt[0]])
    ctrl_inv = np.array([1.0 / PHI_CMD_SCALE_RAD, 1.0 / max(float(np.ptp(v.hip_vx)), 1e-9)])
    if not speed_policy:
        ctrl_inv = np.zeros(2)
    return np.concatenate([ref, ctrl_ref]), np.concatenate([inv, ctrl_inv])


def _keys(warm: Warmup, cond: Mapping[str, np.ndarray]) -> tuple[np.ndarray, tuple]:
    """Each condition's kernel inputs as bytes (a walker of it started at phase 0), and the
    inputs themselves (parameter rows, experiment rows, start)."""
    n = len(next(iter(cond.values())))
    s, d, t0 = warm.snapshot(np.zeros(n))
    p, e = scenario.kernel_inputs(
        warm.reading,
        cond,
        t0,
        x_onset=s[:, HIP_X],
        v_steady=warm.speed,
        cpg_target=warm.cpg_target,
    )
    keys = batch.row_keys(np.concatenate([p, e[:, :N_EXP_WALKER]], axis=1))
    return keys, (p, e, s, d, t0)


def walker_cycles(
    warm: Warmup,
    cols: Mapping[str, np.ndarray],
    horizon_s: float,
    backend,
    h_fall: float,
    settle_s: float = SETTLE_S,
) -> Cycles:
    """Each walker's limit cycle (`Cycles`) for walkers `cols` (`scenario.walker_columns`)
    of a `horizon_s` run; condition cycles from warm-ups of max(`settle_s`, `HORIZONS` x
    `horizon_s`) from every phase of `START_PHASES` (see the module)."""
    settle_s = max(settle_s, HORIZONS * horizon_s)
    n = len(next(iter(cols.values())))
    # a reset walker's cycle is its condition's without the reset: the reset pulls the CPG
    # to that cycle's own touchdown state, which leaves the cycle itself as it is. A
    # perturbation with no cycle (rough ground, gusts) is left out of the condition too:
    # such a walker never settles (`has_cycle` False), but its rhythm and its reset target
    # are those of the rest of its condition (phi_m held on level ground, say)
    cond = {**scenario.persistent(cols), RESET: np.zeros(n)}
    for a in AXES:
        if not a.periodic and a.name in cond:
            cond[a.name] = np.full_like(cond[a.name], a.default)
    keys, (p, e, s, d, t0) = _keys(warm, cond)
    unperturbed = scenario.own_values(warm.reading, list(cols))
    base_key, _ = _keys(warm, scenario.walker_columns(unperturbed, 1))
    uniq, first, which = np.unique(keys, return_index=True, return_inverse=True)
    which = which.reshape(-1)
    speed = e[:, EXP["policy"]] > 0  # the speed policy, as the kernel reads it
    none = scenario.aperiodic(cols)
    drift = scenario.drifting(cols)
    ref = np.zeros((n, len(COORDS)))
    inv = np.zeros((n, len(COORDS)))
    step_s = np.full(n, warm.step_s)
    has = np.zeros(n, dtype=bool)
    condition = np.zeros(n, dtype=np.int64)
    cpg = np.tile(warm.cpg_target(), (n, 1))
    todo = []
    for u, k in enumerate(uniq):
        idx = np.flatnonzero(which == u)
        j = first[u]
        if bytes(k) == bytes(base_key[0]):
            r, i = base_scales(warm, False)
            ref[idx], inv[idx], has[idx] = r, i, ~none[idx]
            continue
        condition[idx] = u + 1
        _, i = base_scales(warm, bool(speed[j]))
        for c, on in drift.items():  # coordinates that are not periodic under it
            i[COORDS.index(c)] = 0.0 if on[j] else i[COORDS.index(c)]
        inv[idx] = i
        cache_key = (repr(backend), h_fall, settle_s, bytes(k))
        if cache_key not in warm.cycle_cache:
            todo.append((j, i, cache_key))
    if todo:
        m = len(START_PHASES)
        rows = np.array([j for j, _, _ in todo])
        rep = {k: np.repeat(np.asarray(v)[rows], m) for k, v in cond.items()}
        s_, d_, t_ = warm.snapshot(np.tile(START_PHASES, len(rows)))
        p_, e_ = scenario.kernel_inputs(warm.reading, rep, t_, x_onset=s_[:, HIP_X],
                                        v_steady=warm.speed, cpg_target=warm.cpg_target)  # fmt: skip
        scales = np.repeat(np.array([i for _, i, _ in todo]), m, axis=0)
        found = _condition_cycles(warm, p_, e_, s_, d_, t_, scales, backend, h_fall, settle_s)
        for q, (_, i, cache_key) in enumerate(todo):
            warm.cycle_cache[cache_key] = _one_cycle(found[q * m : (q + 1) * m], i)
    for u, k in enumerate(uniq):
        if bytes(k) == bytes(base_key[0]):
            continue
        idx = np.flatnonzero(which == u)
        got = warm.cycle_cache[(repr(backend), h_fall, settle_s, bytes(k))]
        if got is not None:
            ref[idx], step_s[idx], cpg[idx] = got
            has[idx] = ~none[idx]
    return Cycles(ref, inv, step_s, has, condition, cpg)


def _one_cycle(starts: list, inv: np.ndarray):
    """The condition's section state and step period from its starts' (`_cycle_of` each), or
    None unless every start that did not fall in the transient found a cycle, at least two
    did, and all found the same one (within `CYCLE_TOL`)."""
    starts = [x for x in starts if not isinstance(x, str)]
    if len(starts) < 2 or any(x is None for x in starts):
        return None
    refs = np.array([r for r, _, _ in starts])
    ref = refs.mean(axis=0)
    if float(np.max(np.abs(refs - ref) * inv)) > CYCLE_TOL:
        return None  # two gaits, or one still converging
    cpg = np.mean([c for _, _, c in starts], axis=0)
    return ref, float(np.mean([st for _, st, _ in starts])), cpg


def _condition_cycles(warm, p, e, s, d, t0, scales, backend, h_fall, settle_s) -> list:
    """(section state over `COORDS`, step period in s) of each condition walker (rows of
    `p`, `e` from the snapshots `s`, `d` at times `t0`, one per start), `TRANSIENT` where it
    fell within the first horizon, or None where it did not come back to its cycle within
    `settle_s` (`scales`: each one's 1 / scale of `COORDS`)."""
    e = e.copy()
    e[:, EXP["t_stat"]] = t0 + settle_s / 2  # the step period over the second half
    r = warm.reading
    n1 = int(round(settle_s / warm.dt))
    s, d, _ = backend.simulate(r, s, p, e, d, n1, warm.dt, h_fall=h_fall)
    n2 = int(np.ceil((N_SECTIONS + 0.6) * 2 * warm.step_s / warm.dt))
    early = t0 + settle_s / HORIZONS  # s: a fall before this is the transient's
    out: list = []
    for b in range(0, len(p), BATCH):
        sl = slice(b, b + BATCH)
        _, _, tr = backend.simulate(r, s[sl], p[sl], e[sl], d[sl], n2, warm.dt, h_fall=h_fall,
                                    trace_every=1, n_trace=len(p[sl]))  # fmt: skip
        assert tr is not None, "a traced run returns its trace"
        for j in range(len(tr)):
            dv = DiscView(d[b + j])
            fell_early = dv.fallen and dv.t_fall < early[b + j]
            out.append(TRANSIENT if fell_early else _cycle_of(tr[j], dv, scales[b + j]))
    return out


def _cycle_of(tr: np.ndarray, dv: DiscView, inv: np.ndarray):
    """The section state and step period of one condition walker's trace `tr` (every step
    over `N_SECTIONS` strides and more), or None if it is not on a cycle: it fell, stepped
    twice with one leg, or its touchdown states scatter by more than `CYCLE_TOL` (scaled by
    `inv`)."""
    if dv.fallen or dv.diverged or dv.n_alt < 4 or dv.n_same > 0:
        return None
    tr = tr[np.isfinite(tr[:, 0])]
    v = PackedView(tr)
    at = np.flatnonzero(np.diff(v.t_td_a) != 0)  # the samples at leg A's touchdowns
    if len(at) < N_SECTIONS:
        return None
    at = at[-N_SECTIONS:]
    # the state compared at a touchdown (`events.settle`): phi_cmd as that touchdown set it
    x = np.array([[v[c][i] for c in SETTLE_COORDS] + [v.phi_cmd[i + 1], v.v_filt[i]] for i in at])
    ref = x.mean(axis=0)
    if float(np.max(np.abs(x - ref) * inv)) > CYCLE_TOL:
        return None
    cpg = np.array([[v[c][i] for c in CPG_COORDS] for i in at]).mean(axis=0)
    return ref, float(dv.step_sum / dv.n_alt), cpg


TWIN_SAMPLE = 20  # steps between a twin's trace samples (a touchdown time is exact in each)


def twin_touchdowns(
    warm: Warmup,
    cols: Mapping[str, np.ndarray],
    t_end: float,
    backend,
    h_fall: float,
    cpg_target: np.ndarray,
) -> list[np.ndarray]:
    """Leg A touchdown times (s, sorted) up to `t_end` of each walker's *twin*: the walker
    from its own onset snapshot with its condition (`scenario.persistent`) but none of its
    transients (no push, no window, no patch), the reference a phase shift is read against
    where the condition has a cycle of its own. Twins with the same inputs and onset are run
    once (per warm-up, backend and `t_end`: `Warmup.touchdown_cache`). `cpg_target`: each
    walker's CPG reset target (`Cycles.cpg`)."""
    twin = {**scenario.persistent(cols), PHASE: np.asarray(cols[PHASE])}
    s, d, t0 = scenario.start(warm, twin)
    p, e = scenario.kernel_inputs(
        warm.reading, twin, t0, x_onset=s[:, HIP_X], v_steady=warm.speed, cpg_target=cpg_target
    )
    keys = [
        bytes(k)
        for k in batch.row_keys(np.concatenate([p, e[:, :N_EXP_WALKER], t0[:, None]], axis=1))
    ]
    tag = ("twin", repr(backend), h_fall, t_end)
    cache = {k: warm.touchdown_cache.get((*tag, k)) for k in keys}
    todo = list({k: j for j, k in enumerate(keys) if cache[k] is None}.values())
    for b in range(0, len(todo), BATCH):
        rows = np.array(todo[b : b + BATCH])
        m = max(0, int(np.ceil((t_end - float(t0[rows].min())) / warm.dt)))
        _, _, tr = backend.simulate(
            warm.reading,
            s[rows],
            p[rows],
            e[rows],
            d[rows],
            m,
            warm.dt,
            h_fall=h_fall,
            trace_every=TWIN_SAMPLE,
            n_trace=len(rows),
        )
        assert tr is not None, "a traced run returns its trace"
        for j, x in zip(rows, tr, strict=True):
            t_td = PackedView(x[np.isfinite(x[:, 0])]).t_td_a
            cache[keys[j]] = np.unique(np.concatenate([[t0[j]], t_td[t_td >= t0[j]]]))
            warm.touchdown_cache[(*tag, keys[j])] = cache[keys[j]]
    return [np.asarray(cache[k]) for k in keys]  # every key is filled by now


__all__ = ["COORDS", "Cycles", "base_scales", "twin_touchdowns", "walker_cycles"]
