"""scipy peer: ``scipy.integrate.solve_ivp`` on one walker at a time, the naive baseline.

Each dt step is one `solve_ivp` call (RK45, i.e. Dormand-Prince 5(4), held to a single step
of dt by `first_step = max_step = dt` and loose tolerances) on the reference right-hand
side; the contact events and the fall check run between calls, as in every other tool. It
is a different Runge-Kutta scheme than the kernel's RK4, so its state differs from the
reference by the schemes' truncation error, not by round-off. Needs scipy.
"""

from __future__ import annotations

import numpy as np

from kernels import equations as eq
from kernels.layout import N_STATE, D
from kernels.params import Reading


def _integrate_solve_ivp(s, t, dt, d, c):
    """`equations.rk4_step`'s signature, integrated by scipy's RK45 over one fixed step."""
    # deferred: loads scipy
    from scipy.integrate import solve_ivp

    def f(tt, y):
        return np.asarray(eq.rhs(list(y), t, d, c), dtype=float)

    y0 = np.asarray(s, dtype=float)
    t1 = t + dt
    h = t1 - t  # dt as representable at t
    sol = solve_ivp(f, (t, t1), y0, method="RK45", first_step=h, max_step=h, rtol=1e6, atol=1e6)
    return list(sol.y[:, -1])


def simulate(reading: Reading, states, params, exp, disc, n_steps, dt, h_fall=0.5):
    """Same contract as `kernels.reference.simulate` (no trace); walkers one by one."""
    outs, outd = [], []
    for i in range(states.shape[0]):
        s, d = list(states[i].astype(float)), list(disc[i].astype(float))
        p, e = eq.ParamView(list(params[i])), list(exp[i])
        with np.errstate(all="ignore"):
            for _ in range(n_steps):
                if d[D["fallen"]] + d[D["diverged"]] > 0.5:
                    break
                c = eq.Ctx(p, e, reading.variant, reading.weights)
                s, d = eq.full_step(s, d, dt, c, h_fall, integrate=_integrate_solve_ivp)
                s, d = [float(x) for x in s], [float(x) for x in d]
        outs.append(s)
        outd.append(d)
    return np.array(outs)[:, :N_STATE], np.array(outd), None
