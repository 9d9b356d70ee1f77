"""numba port of the model: the traced step (kernels.codegen) in an njit prange loop.

The strongest simple CPU peer: the same equations, the same RK4 step and contact update,
compiled by numba, one walker per prange iteration. Needs the ``bench`` extra (numba).
"""

from __future__ import annotations

import numpy as np

from kernels.codegen import trace_step
from kernels.layout import N_STATE, D
from kernels.params import Reading

_cache: dict = {}


def build(reading: Reading, poly_trig: bool = False):
    """(run, traced) where run(xs, prm, ex, n_steps, dt, h_fall) integrates in place.

    `poly_trig`: sin/cos by flexwalk's polynomial (as in the Taichi kernel), not libm.
    """
    key = (reading.variant, reading.weights, poly_trig)
    if key in _cache:
        return _cache[key]
    # deferred: loads numba, scipy
    import numba

    tr = trace_step(reading, poly_trig)
    ns: dict = {}
    exec(compile(tr.source, "<flexwalk-traced-step>", "exec"), ns)  # noqa: S102
    step = numba.njit(fastmath=False, cache=False)(ns["step"])
    fallen, diverged = N_STATE + D["fallen"], N_STATE + D["diverged"]

    @numba.njit(parallel=True, fastmath=False)
    def run(xs, prm, ex, n_steps, dt, h_fall):
        for i in numba.prange(xs.shape[0]):
            x = xs[i].copy()
            out = np.empty_like(x)
            for _ in range(n_steps):
                if x[fallen] + x[diverged] > 0.5:
                    break
                step(x, prm[i], ex[i], dt, h_fall, out)
                x[:] = out
            xs[i] = x

    _cache[key] = (run, tr)
    return run, tr


def simulate(reading, states, params, exp, disc, n_steps, dt, h_fall=0.5, poly_trig=False):
    """Same contract as `kernels.reference.simulate` (no trace)."""
    run, _ = build(reading, poly_trig)
    xs = np.ascontiguousarray(np.concatenate([states, disc], axis=1))
    run(
        xs,
        np.ascontiguousarray(params),
        np.ascontiguousarray(exp),
        int(n_steps),
        float(dt),
        float(h_fall),
    )
    return xs[:, :N_STATE].copy(), xs[:, N_STATE:].copy(), None
