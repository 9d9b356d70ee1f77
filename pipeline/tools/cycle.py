"""The gait's limit cycle as an object: `flexwalk cycle`.

Poincare section: leg A's ankle descending through `H_SECTION_M` above the ground in late
swing, the last such crossing before its touchdown (just before the touchdown, so the section
sits in smooth flight of the swing foot, not on the contact event itself). The section state
is the continuous state without hip x (the gait is periodic up to a translation) plus the
stance foot's anchor relative to the hip (`layout`'s ``ax_b``: the ground spring's rest point
is state too). Each crossing is interpolated linearly between the two RK4 steps that bracket
it.

The orbit is found by shooting from the warmed-up gait (`pipeline.stages.warmup`); its multipliers
come from `pipeline.analysis.floquet` on the batched kernel. Coordinates that cannot reach the
body (the posture neurons of a reading whose gate is a kinematic latch) form a driven block
of their own; they are named in ``inert_coordinates`` and left out of the multipliers.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from kernels import equations as eq
from kernels.backend import Backend
from kernels.body import Kin
from kernels.layout import (
    HIP_X,
    N_NEURON,
    N_STATE,
    NEVER_S,
    PACKED_NAMES,
    Q_NAMES,
    PackedView,
    S,
)
from kernels.params import Reading
from pipeline.analysis.floquet import Multipliers, crossing, fit_multipliers
from pipeline.scenario import kernel_inputs, walker_columns
from pipeline.stages.warmup import continued_warmup, run_warmup

PX = {n: k for k, n in enumerate(PACKED_NAMES)}  # column of each name in a packed row
H_SECTION_M = 0.005  # m, swing ankle height that defines the section
# The sweep's 5e-4 s step puts contact events on a coarse grid: the return map then jumps by
# about 1e-2 of each coordinate's range as an event moves by one step, more than the finite
# differences can average out. At 1e-4 s the jumps are ~2e-3 and the multipliers settle
# (docs/findings/limit-cycle.md, has the convergence table).
DT_CYCLE_S = 1e-4  # s
FD_STEP = 3e-2  # perturbation length, in units of each coordinate's range over the orbit
PAIRS_PER_DIM = 10  # random +/- direction pairs per dimension of the section
CYCLE_COORDS = (
    Q_NAMES[1:]
    + tuple(f"d{n}" for n in Q_NAMES)
    + tuple(f"u{i}" for i in range(1, N_NEURON + 1))
    + tuple(f"v{i}" for i in range(1, N_NEURON + 1))
    + ("ax_b_rel",)  # m, stance anchor of leg B minus hip x
)
BODY_COORDS = tuple(n for n in CYCLE_COORDS if n[0] in "xd" or n == "ax_b_rel")


class CycleError(RuntimeError):
    """The orbit could not be found (a walker did not return to the section)."""


def section_coords(rows: np.ndarray) -> np.ndarray:
    """(K, len(CYCLE_COORDS)) section coordinates of packed rows (K, NX)."""
    v = PackedView(rows)
    cols = [v[n] for n in CYCLE_COORDS[:-1]] + [v.ax_b - v.hip_x]
    return np.stack(cols, axis=-1)


def _ankle_height(rows: np.ndarray, reading: Reading) -> np.ndarray:
    """Leg A's ankle height above level ground (m) of packed rows."""
    v = PackedView(rows)
    pv = eq.ParamView(list(reading.params.vector()))
    k = Kin([v[f"x{i}"] for i in range(1, 7)], [v[f"dx{i}"] for i in range(1, 7)], pv)
    return np.asarray(k.ya, dtype=float)


def _section_row(tr: np.ndarray, reading: Reading, dt: float, after: int) -> np.ndarray | None:
    """The packed row where leg A's ankle last crosses H_SECTION_M downward before its first
    touchdown after sample `after` of one walker's trace (T, NX); None if it did not."""
    ca = PackedView(tr).contact_a
    td = np.flatnonzero((ca[1:] > 0.5) & (ca[:-1] < 0.5)) + 1
    td = td[td > after]
    if not len(td):
        return None
    hit = crossing(_ankle_height(tr, reading) - H_SECTION_M, after, int(td[0]))
    if hit is None:
        return None
    i, a = hit
    row = tr[i].copy()
    row[:N_STATE] = (1.0 - a) * tr[i, :N_STATE] + a * tr[i + 1, :N_STATE]
    row[PX["t"]] = tr[i, PX["t"]] + a * dt
    return row


@dataclass(frozen=True)
class ReturnMap:
    """Section state -> next section state, for a batch, on one backend."""

    reading: Reading
    backend: Backend
    dt: float  # s
    period_guess: float  # s
    template: np.ndarray  # packed row on the section: discrete state, hip x, time
    h_fall: float = 0.5  # m
    window: float = 0.1  # traced window, in periods

    def rows(self, z: np.ndarray) -> np.ndarray:
        """Packed rows of section coordinates z (K, n), hip x and discrete state from the template."""
        rows = np.tile(self.template, (len(z), 1))
        for k, name in enumerate(CYCLE_COORDS[:-1]):
            rows[:, S[name]] = z[:, k]
        rows[:, PX["ax_b"]] = self.template[HIP_X] + z[:, -1]
        return rows

    def flow(self, rows: np.ndarray) -> np.ndarray:
        """Packed rows at each walker's next section crossing (after half a period)."""
        k, t0 = len(rows), self.period_guess
        p, e = kernel_inputs(self.reading, walker_columns({}, 1), np.array([NEVER_S]))
        s, d = rows[:, :N_STATE].copy(), rows[:, N_STATE:].copy()
        n_pre = int(0.75 * t0 / self.dt)  # untraced: the section is later than this
        s, d, _ = self.backend.simulate(
            self.reading, s, p, e, d, n_pre, self.dt, h_fall=self.h_fall
        )
        out = np.full_like(rows, np.nan)
        todo = np.ones(k, dtype=bool)
        n_win = max(2, int(self.window * t0 / self.dt))
        prev = None  # the previous window: a crossing may straddle two
        for _ in range(int(1.0 / self.window) + 1):
            s, d, tr = self.backend.simulate(
                self.reading,
                s,
                p,
                e,
                d,
                n_win,
                self.dt,
                h_fall=self.h_fall,
                trace_every=1,
                n_trace=k,
            )
            assert tr is not None, "a traced run returns its trace"
            full = tr if prev is None else np.concatenate([prev, tr], axis=1)
            for j in np.flatnonzero(todo):
                row = _section_row(full[j], self.reading, self.dt, 0)
                if row is not None:
                    out[j], todo[j] = row, False
            if not todo.any():
                return out
            prev = tr
        raise CycleError(f"{int(todo.sum())} of {k} walkers did not return to the section")

    def __call__(self, z: np.ndarray) -> np.ndarray:
        return section_coords(self.flow(self.rows(z)))


POSTURE_COORDS = tuple(f"{x}{i}" for x in "uv" for i in range(13, 17))


def inert_coordinates(reading: Reading) -> list[str]:
    """Coordinates with no path to the body: the posture neurons 13-16, when the reading's
    gate does not read them (a kinematic or contact latch) and none of them projects to the
    CPG. They are a driven block (they oscillate at their own rate, so the full state is not
    even periodic); `tests/test_cycle.py` checks the claim on the kernel, bitwise."""
    if reading.variant.gate in ("literal", "swap"):
        return []
    for i, j, _ in reading.weights:
        src, dst = (i, j) if reading.variant.weight_direction == "from_i_to_j" else (j, i)
        if src >= 13 and dst <= 12:
            return []
    return list(POSTURE_COORDS)


def limit_cycle(
    reading: Reading,
    backend: Backend,
    *,
    dt: float = DT_CYCLE_S,
    phi_c: float | None = None,
    warmup_s: float = 10.0,
    shots: int = 3,
    h: float = FD_STEP,
    n_pairs: int | None = None,
    seed: int = 0,
    h_fall: float = 0.5,
    continue_from: float | None = None,
) -> dict:
    """The periodic orbit of `reading` (φ_c held at `phi_c` rad from t = 0 if given) and its
    Floquet multipliers. Returns the `flexwalk cycle --json` object (SI units).
    `continue_from` (rad): reach `phi_c` by continuation from the gait at that φ_c instead
    of from the reading's start (`warmup.continued_warmup`)."""
    if continue_from is not None:
        if phi_c is None:
            raise ValueError("continue_from: needs a phi_c to continue to")
        warm = continued_warmup(reading, backend, dt, phi_c, continue_from, warmup_s, h_fall)
        reading = warm.reading
    else:
        if phi_c is not None:
            reading = replace(reading, params=replace(reading.params, phi_normal=float(phi_c)))
        warm = run_warmup(reading, backend, dt, warmup_s, h_fall)
    period = warm.stride_s
    probe = ReturnMap(reading, backend, dt, period, warm.snapshots[0], h_fall)
    row = probe.flow(warm.snapshots[:1])[0]
    scale = np.maximum(np.ptp(section_coords(warm.snapshots), axis=0), 1e-9)
    z = section_coords(row[None])[0]
    fmap = replace(probe, template=row)
    inert = inert_coordinates(reading)
    active = np.array([n not in inert for n in CYCLE_COORDS])
    res = []
    for _ in range(shots):  # shooting: the return map's own iterates
        nxt = fmap.flow(fmap.rows(z[None]))[0]
        z_next = section_coords(nxt[None])[0]
        res.append(float(np.max(np.abs((z_next - z) / scale)[active])))
        period = float(nxt[PX["t"]] - fmap.template[PX["t"]])
        stride = float(nxt[HIP_X] - fmap.template[HIP_X])
        fmap = replace(fmap, template=nxt, period_guess=period)
        z = z_next
    sub = np.flatnonzero(active)

    def f_active(za: np.ndarray) -> np.ndarray:
        full = np.tile(z, (len(za), 1))
        full[:, sub] = za
        return fmap(full)[:, sub]

    grad = _section_gradient(fmap, z)[sub]
    pairs = n_pairs or PAIRS_PER_DIM * (len(sub) - 1)
    mult = fit_multipliers(f_active, z[sub], scale[sub], grad=grad, h=h, n_pairs=pairs, seed=seed)
    out = _summary(reading, dt, period, stride, z, res, inert, mult, phi_c)
    out["continued_from_phi_c_rad"] = continue_from
    return out


def _section_gradient(fmap: ReturnMap, z: np.ndarray, eps: float = 1e-7) -> np.ndarray:
    """d(ankle height)/dz at z, by central differences (the section's normal)."""
    n = len(z)
    zz = np.concatenate([z + eps * np.eye(n), z - eps * np.eye(n)])
    hgt = _ankle_height(fmap.rows(zz), fmap.reading)
    return (hgt[:n] - hgt[n:]) / (2 * eps)


def _summary(reading, dt, period, stride, z, res, inert, mult: Multipliers, phi_c) -> dict:
    mu = mult.multipliers
    return {
        "model": reading.name,
        "phi_c_rad": None if phi_c is None else float(phi_c),
        "dt_s": dt,
        "section": f"leg A ankle descending through {H_SECTION_M} m before touchdown",
        "period_s": period,
        "stride_length_m": stride,
        "speed_mps": stride / period,
        "shooting_residual": res,
        "section_state": {n: float(x) for n, x in zip(CYCLE_COORDS, z, strict=True)},
        "inert_coordinates": inert,
        "floquet_multipliers": [[float(m.real), float(m.imag)] for m in mu],
        "max_abs_multiplier": mult.max_abs,
        "max_abs_multiplier_ci95": list(mult.max_abs_ci),
        "fd_step_scaled": mult.h,
        "fd_pairs": mult.n_pairs,
    }
