"""Warm start: simulate the unperturbed gait once, keep one gait cycle of snapshots.

Phase 0 is leg A's touchdown. A walker with onset phase φ starts from the snapshot taken
φ of a stride after that touchdown, and its push begins at that snapshot's time, so it
continues exactly (bitwise) the trajectory a cold-started walker would have followed.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from kernels import batch
from kernels.layout import (
    CPG_COORDS,
    N_STATE,
    NEVER_S,
    SETTLE_COORDS,
    D,
    DiscView,
    PackedView,
)
from kernels.params import PI, Reading
from pipeline.scenario import kernel_inputs, walker_columns

# The summaries the kernel sums after t_stat (steps, knee angles, contact times). The warm-up
# sums its own over its second half; a walker started from a snapshot starts them afresh, as
# a walker integrated from t = 0 with its own t_stat has them: zero until then.
STEADY_SUMS = (
    "n_alt",
    "n_same",
    "step_sum",
    "step_sumsq",
    "knee_n",
    "knee_sum",
    "knee_sumsq",
    "ds_time",
    "air_time",
    "stat_time",
    "pert_steps",  # steps on the perturbation (`kernels.events.perturbed_steps`)
    "in_break",
    # the ground's friction measures (`kernels.events.ground_grip`), from onset or t_stat on
    "slip_m",
    "slip_steps",
    "rcof_peak",
    "rcof_n",
    "rcof_above",
    "slipped_a",
    "slipped_b",
)


class WarmupError(RuntimeError):
    """The unperturbed gait did not settle into walking."""


@dataclass(frozen=True)
class Warmup:
    reading: Reading
    dt: float  # s
    t_touchdown: float  # s, leg A touchdown at phase 0
    stride_s: float  # s, A touchdown to A touchdown
    step_s: float  # s, mean step period (between alternate touchdowns)
    snapshots: np.ndarray  # (K, layout.NX) packed rows, one per step over one stride
    # `unperturbed_touchdowns` per (backend, h_fall): (t_end it covers, the times)
    touchdown_cache: dict = field(default_factory=dict, compare=False, repr=False)
    # `pipeline.stages.conditions`' cycle of each condition, per (backend, h_fall, settings, inputs)
    cycle_cache: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def speed(self) -> float:
        """Mean hip speed (m/s) over the recorded stride."""
        v = PackedView(self.snapshots)
        return float((v.hip_x[-1] - v.hip_x[0]) / (v.t[-1] - v.t[0]))

    def section(self) -> tuple[np.ndarray, np.ndarray]:
        """The limit cycle on its Poincare section (leg A touchdown, phase 0): the state of
        `layout.SETTLE_COORDS` there, and 1 / each coordinate's range over the stride (the
        scale of the early-exit distance)."""
        v = PackedView(self.snapshots)
        ref = np.array([v[n][0] for n in SETTLE_COORDS])
        span = np.array([np.ptp(v[n]) for n in SETTLE_COORDS])
        return ref, 1.0 / np.maximum(span, 1e-9)

    def cpg_target(self) -> np.ndarray:
        """The CPG's state (`kernels.layout.CPG_COORDS`) on the limit cycle at leg A's
        touchdown: the first snapshot's, the CPG-reset strategy's target."""
        v = PackedView(self.snapshots)
        return np.array([v[n][0] for n in CPG_COORDS])

    def snapshot(self, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(states, discrete states, onset times in s) for onset phases in [0, 1)."""
        k = np.minimum(
            np.round(np.asarray(phase) * self.stride_s / self.dt).astype(int),
            len(self.snapshots) - 1,
        )
        x = PackedView(self.snapshots[k])
        disc = x.disc.copy()
        disc[:, [D[n] for n in STEADY_SUMS]] = 0.0  # a walker's summaries are its own
        return x.state.copy(), disc, x.t.copy()


def unperturbed_touchdowns(warm: Warmup, backend, t_end: float, h_fall: float) -> np.ndarray:
    """Leg A touchdown times (s) of the unperturbed walker up to `t_end`: the warm-up's own
    trajectory continued from its first snapshot (every snapshot lies on it, so this is the
    unperturbed walker of every onset phase), with the warm-up's inputs; sampled every 20
    steps, far more often than a touchdown comes. Computed once per warm-up and backend for
    the longest `t_end` asked so far (a longer continuation has the same earlier touchdowns,
    bit for bit), so a sweep's chunks do not each run it again."""
    key = (repr(backend), h_fall)
    hit = warm.touchdown_cache.get(key)
    if hit is not None and hit[0] >= t_end:
        return hit[1][hit[1] <= t_end]
    s0 = PackedView(warm.snapshots[:1])
    unperturbed = walker_columns({}, 1)
    p, e = kernel_inputs(warm.reading, unperturbed, np.array([NEVER_S]), t_stat=np.array([0.0]))
    n = max(0, int(np.ceil((t_end - float(s0.t[0])) / warm.dt)))
    _, _, tr = backend.simulate(
        warm.reading,
        s0.state.copy(),
        p,
        e,
        s0.disc.copy(),
        n,
        warm.dt,
        h_fall=h_fall,
        trace_every=20,
        n_trace=1,
    )
    t_td = PackedView(tr[0][np.isfinite(tr[0][:, 0])]).t_td_a
    times = np.unique(np.concatenate([[warm.t_touchdown], t_td[t_td >= warm.t_touchdown]]))
    warm.touchdown_cache[key] = (t_end, times)
    return times


def run_warmup(
    reading: Reading,
    backend,
    dt: float,
    warmup_s: float,
    h_fall: float,
    start: np.ndarray | None = None,
) -> Warmup:
    """Integrate one unperturbed walker for `warmup_s`, then record one stride of snapshots.
    It starts from the reading's start, or from the packed row `start` (`layout.NX`: a gait
    to continue, `continued_warmup`), whose clock goes on."""
    if start is None:
        s, d = batch.initial(reading, 1)
    else:
        row = PackedView(np.asarray(start, dtype=float)[None, :])
        s, d = row.state.copy(), row.disc.copy()
        d[:, [D[n] for n in STEADY_SUMS]] = 0.0
    t0 = float(d[0, D["t"]])
    unperturbed = walker_columns({}, 1)  # every axis at its default, no onset
    t_stat = np.array([t0 + warmup_s / 2])
    p, e = kernel_inputs(reading, unperturbed, np.array([NEVER_S]), t_stat=t_stat)
    n1 = int(round(warmup_s / dt))
    s, d, _ = backend.simulate(reading, s, p, e, d, n1, dt, h_fall=h_fall)
    dv = DiscView(d[0])
    if dv.fallen or dv.diverged or dv.n_alt < 4 or dv.n_same > 0:
        phi_c = reading.params.phi_normal / PI
        if dv.fallen or dv.diverged:
            what = f"it {'fell' if dv.fallen else 'diverged'}"
        else:
            what = (
                f"{int(dv.n_alt)} alternating and {int(dv.n_same)} same-leg steps; a steady "
                "gait needs 4 or more alternating and none by the same leg"
            )
        raise WarmupError(
            f"the unperturbed warm-up of model reading {reading.name!r} at φ_c = "
            f"{phi_c:.4g}π does not walk steadily: after {warmup_s:g} s {what}. That is "
            "where this start stops converging at this φ_c, not necessarily the end of the "
            "reading's gait (docs/findings/limit-cycle.md)"
        )
    step = dv.step_sum / dv.n_alt
    n2 = int(np.ceil(2.6 * 2 * step / dt))
    _, _, tr = backend.simulate(
        reading, s, p, e, d, n2, dt, h_fall=h_fall, trace_every=1, n_trace=1
    )
    tr = tr[0]
    trv = PackedView(tr)
    t_td = trv.t_td_a
    changes = np.flatnonzero(np.diff(t_td) != 0) + 1  # sample where a new touchdown shows
    if len(changes) < 2:
        raise WarmupError(f"model reading {reading.name!r}: leg A did not touch down twice")
    i0, i1 = changes[0] - 1, changes[1] - 1  # the samples taken at the touchdown times
    t0, t1 = trv.t[i0], trv.t[i1]
    return Warmup(
        reading=reading,
        dt=dt,
        t_touchdown=float(t0),
        stride_s=float(t1 - t0),
        step_s=float(step),
        snapshots=tr[i0:i1].copy(),
    )


CONTINUE_STEP_RAD = 0.0025 * PI  # rad, the largest change of phi_c per continuation step
CONTINUE_HOLD_S = 2.0  # s, each continuation step is held this long


def continued_warmup(
    reading: Reading,
    backend,
    dt: float,
    phi_c: float,
    from_phi_c: float,
    warmup_s: float,
    h_fall: float,
    step_rad: float = CONTINUE_STEP_RAD,
    hold_s: float = CONTINUE_HOLD_S,
) -> Warmup:
    """The warm-up of `reading` at a constant `phi_c` (rad) reached by continuation: the gait
    at `from_phi_c` (its own warm-up from the reading's start), then phi_c moved to `phi_c` in
    steps of at most `step_rad`, each held `hold_s` s, the state carried on; at `phi_c` the
    usual `warmup_s` and a stride of snapshots. It follows the orbit where a start from rest
    no longer converges (beyond phi_f, docs/findings/limit-cycle.md)."""

    def at(phi: float) -> Reading:
        return replace(reading, params=replace(reading.params, phi_normal=float(phi)))

    w = run_warmup(at(from_phi_c), backend, dt, warmup_s, h_fall)
    row = w.snapshots[-1]
    n = max(1, int(np.ceil(abs(phi_c - from_phi_c) / step_rad)))
    for phi in np.linspace(from_phi_c, phi_c, n + 1)[1:-1]:
        s, d = row[None, :N_STATE].copy(), row[None, N_STATE:].copy()
        r = at(float(phi))
        t_stat = np.array([float(d[0, D["t"]])])
        p, e = kernel_inputs(r, walker_columns({}, 1), np.array([NEVER_S]), t_stat=t_stat)
        n_hold = int(round(hold_s / dt))
        s, d, _ = backend.simulate(r, s, p, e, d, n_hold, dt, h_fall=h_fall)
        dv = DiscView(d[0])
        if dv.fallen or dv.diverged or dv.n_same > 0:
            raise WarmupError(
                f"model reading {reading.name!r}: the continuation from φ_c = "
                f"{from_phi_c / PI:.4g}π lost the gait at φ_c = {phi / PI:.4g}π "
                f"({'a fall' if dv.fallen else 'same-leg steps' if dv.n_same else 'diverged'})"
            )
        row = np.concatenate([s[0], d[0]])
    return run_warmup(at(phi_c), backend, dt, warmup_s, h_fall, start=row)
