"""NumPy float64 reference: the Taichi kernel's oracle.

It executes the very same `equations` on arrays (one entry per walker), but solves the
mass-matrix system densely with ``numpy.linalg.solve`` instead of the block elimination,
so agreement with the kernel also checks the elimination.
"""

from __future__ import annotations

import numpy as np

from . import batch
from . import equations as eq
from .backend import BackendSpec
from .layout import N_NEURON, NX, U0, V0, D
from .neural import initial_state
from .params import PARAM_NAMES, Reading, weight_pattern


def _dense_solve(pm: list[list], qv: list) -> list:
    n = np.broadcast(*[np.asarray(x) for row in pm for x in row], *qv).shape
    a = np.empty(n + (6, 6))
    for r in range(6):
        for c in range(6):
            a[..., r, c] = pm[r][c]
    b = np.stack([np.broadcast_to(x, n) for x in qv], axis=-1)
    x = np.linalg.solve(a, b[..., None])[..., 0]
    return [x[..., r] for r in range(6)]


def _cols(a: np.ndarray) -> list[np.ndarray]:
    return [a[:, k] for k in range(a.shape[1])]


def derivative(
    reading: Reading,
    states: np.ndarray,
    t: float | np.ndarray,
    params: np.ndarray,
    exp: np.ndarray,
    disc: np.ndarray,
) -> np.ndarray:
    """ds/dt, shape (N, 44), for states (N, 44) at time t (s)."""
    c = eq.Ctx(
        eq.ParamView(_cols(params)),
        _cols(exp),
        reading.variant,
        reading.weights,
        solve=_dense_solve,
    )
    out = eq.rhs(_cols(states), t, _cols(disc), c)
    n = states.shape[0]
    return np.stack([np.broadcast_to(np.asarray(x, dtype=float), (n,)) for x in out], axis=1)


def _weights(reading: Reading, cols: list) -> tuple:
    """The reading's (from, to, weight), or each walker's where its rows carry weights after
    the parameters (over `weight_pattern`, as the Taichi kernel reads them)."""
    if len(cols) <= len(PARAM_NAMES):
        return reading.weights
    pattern = weight_pattern(reading.weights)
    return tuple((i, j, cols[len(PARAM_NAMES) + k]) for k, (i, j) in enumerate(pattern))


def simulate(
    reading: Reading,
    states: np.ndarray,
    params: np.ndarray,
    exp: np.ndarray,
    disc: np.ndarray,
    n_steps: int,
    dt: float,
    h_fall: float = 0.5,
    trace_every: int = 0,
    n_trace: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Integrate a batch for `n_steps` steps of `dt` (s); fallen walkers freeze.

    The `kernels.backend.Backend.simulate` contract, trace included: the first `n_trace`
    walkers (all when None), sampled before every `trace_every`-th step, shape
    (walkers, ceil(n_steps / trace_every), `layout.NX`), NaN after a walker's first dead
    state, exactly as the Taichi kernel writes it.
    """
    reading = batch.for_batch(reading, exp, params)
    n = states.shape[0]
    s = _cols(np.array(states, dtype=float))
    d = _cols(np.array(disc, dtype=float))
    cols = _cols(np.broadcast_to(params, (n, np.shape(params)[-1])))
    p = eq.ParamView(cols)
    e = _cols(np.broadcast_to(exp, (n, np.shape(exp)[-1])))
    c = eq.Ctx(p, e, reading.variant, _weights(reading, cols), solve=_dense_solve)
    every = max(1, int(trace_every))
    n_tr = (n if n_trace is None else min(n, int(n_trace))) if trace_every else 0
    tr = np.full((n_tr, -(-n_steps // every), NX), np.nan) if n_tr else None
    # a walker is sampled at step k if it was alive before step k - 1 (its first dead state
    # is its last sample), as the kernel's lanes retire
    alive_before = np.ones(n, dtype=bool)
    with np.errstate(all="ignore"):
        for it in range(n_steps):
            active = (d[D["fallen"]] + d[D["diverged"]] + d[D["settled"]]) < 0.5
            if tr is not None and it % every == 0:
                rows = np.stack(s + d, axis=1)[:n_tr]
                keep = alive_before[:n_tr]
                tr[keep, it // every] = rows[keep]
            alive_before = active
            if not active.any():
                break
            s1, d1 = eq.full_step(s, d, dt, c, h_fall)
            s = [np.where(active, np.broadcast_to(a, (n,)), b) for a, b in zip(s1, s, strict=True)]
            d = [np.where(active, np.broadcast_to(a, (n,)), b) for a, b in zip(d1, d, strict=True)]
    return np.stack(s, axis=1), np.stack(d, axis=1), tr


class ReferenceBackend:
    """The NumPy reference as a `kernels.backend.Backend` (slow; the oracle)."""

    spec = BackendSpec("numpy")

    def simulate(
        self,
        reading: Reading,
        states: np.ndarray,
        params: np.ndarray,
        exp: np.ndarray,
        disc: np.ndarray,
        n_steps: int,
        dt: float,
        *,
        h_fall: float = 0.5,
        trace_every: int = 0,
        n_trace: int = 0,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        return simulate(
            reading, states, params, exp, disc, n_steps, dt, h_fall, trace_every, n_trace
        )

    def derivative(
        self,
        reading: Reading,
        states: np.ndarray,
        t: float,
        params: np.ndarray,
        exp: np.ndarray,
        disc: np.ndarray,
    ) -> np.ndarray:
        return derivative(reading, states, t, params, exp, disc)

    def __repr__(self) -> str:
        return "ReferenceBackend()"


__all__ = ["ReferenceBackend", "derivative", "simulate"]


def cpg_alone(reading: Reading, t_end: float, dt: float, every: int = 10) -> tuple:
    """The 16 neurons alone with the body clamped standing (angles 0, so F_i = 0).

    Returns (times in s, u of shape (samples, 16)) sampled every `every` RK4 steps.
    """
    p = eq.ParamView(reading.params.vector())
    q = [0.0, reading.params.l1 + reading.params.l2, 0.0, 0.0, 0.0, 0.0]
    fb = eq.sensory_feedback(q, p)
    s0 = initial_state(reading)
    u = s0[U0 : U0 + N_NEURON].copy()
    v = s0[V0 : V0 + N_NEURON].copy()

    def f(u, v):
        y = list(np.maximum(u, 0.0))
        du, dv = eq.neurons(list(u), list(v), y, fb, p, reading.variant, reading.weights)
        return np.array(du, dtype=float), np.array(dv, dtype=float)

    ts, us = [], []
    for k in range(int(round(t_end / dt))):
        if k % every == 0:
            ts.append(k * dt)
            us.append(u.copy())
        a1, b1 = f(u, v)
        a2, b2 = f(u + 0.5 * dt * a1, v + 0.5 * dt * b1)
        a3, b3 = f(u + 0.5 * dt * a2, v + 0.5 * dt * b2)
        a4, b4 = f(u + dt * a3, v + dt * b3)
        u = u + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        v = v + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
    return np.array(ts), np.array(us)


def burst_onsets(ts: np.ndarray, u: np.ndarray, t_min: float = 0.0) -> np.ndarray:
    """Times (s) at which a neuron's output f(u) becomes positive, after `t_min`."""
    on = (u[1:] > 0) & (u[:-1] <= 0) & (ts[1:] > t_min)
    return ts[1:][on]
