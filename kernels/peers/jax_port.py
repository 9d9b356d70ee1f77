"""JAX peer: the same equations on jax.numpy arrays, float64, CPU, jit-compiled with a
`fori_loop` over steps. Optional (``pip install jax``); the equations dispatch to jax.numpy
through `kernels.equations._xp`.

Walkers are batched the way the NumPy reference batches them: each state variable is one
array over walkers. `vmap` of a per-walker step over a (walkers, 84) array is equivalent but
ran 10x slower here (1.3e4 against 1.7e5 walker-steps/s at N = 2048), so it is not used.
XLA compiles one program per batch size.
"""

from __future__ import annotations

import numpy as np

from kernels import equations as eq
from kernels.layout import N_DISC, N_STATE, D
from kernels.params import Reading

_cache: dict = {}


def build(reading: Reading):
    """run(xs, prm, ex, n_steps, dt, h_fall) -> xs after n_steps (fallen walkers frozen)."""
    key = (reading.variant, reading.weights)
    if key in _cache:
        return _cache[key]
    # deferred: loads jax
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    v, w = reading.variant, reading.weights
    fallen, diverged = N_STATE + D["fallen"], N_STATE + D["diverged"]

    def step(xs, prm, ex, dt, h_fall):
        n = xs.shape[0]
        s = [xs[:, k] for k in range(N_STATE)]
        d = [xs[:, N_STATE + k] for k in range(N_DISC)]
        p = eq.ParamView([prm[:, k] for k in range(prm.shape[1])])
        e = [ex[:, k] for k in range(ex.shape[1])]
        s, d = eq.full_step(s, d, dt, eq.Ctx(p, e, v, w), h_fall)
        new = jnp.stack(
            [jnp.broadcast_to(jnp.asarray(a, dtype=jnp.float64), (n,)) for a in list(s) + list(d)],
            axis=1,
        )
        done = (xs[:, fallen] + xs[:, diverged] > 0.5)[:, None]
        return jnp.where(done, xs, new)

    @jax.jit
    def run(xs, prm, ex, n_steps, dt, h_fall):
        return jax.lax.fori_loop(0, n_steps, lambda i, x: step(x, prm, ex, dt, h_fall), xs)

    _cache[key] = run
    return run


def simulate(reading, states, params, exp, disc, n_steps, dt, h_fall=0.5):
    """Same contract as `kernels.reference.simulate` (no trace)."""
    # deferred: loads jax
    import jax.numpy as jnp

    run = build(reading)
    xs = jnp.asarray(np.concatenate([states, disc], axis=1), dtype=jnp.float64)
    out = run(
        xs,
        jnp.asarray(params, dtype=jnp.float64),
        jnp.asarray(exp, dtype=jnp.float64),
        int(n_steps),
        float(dt),
        float(h_fall),
    )
    out = np.asarray(out.block_until_ready())
    return out[:, :N_STATE].copy(), out[:, N_STATE:].copy(), None
