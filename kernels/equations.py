"""The model's right-hand side and step, assembled from its physics, written once.

Every term takes plain Python numbers, NumPy arrays (one entry per walker) or Taichi
expressions and uses only the operations of `kernels.ops`, so the same code is traced into
the Taichi kernel and executed by the NumPy reference. Switches come from the compile-time
`Variant`; there is no Python ``if`` on a value.

The physics lives by concern, and this module only assembles it (as brax's pipeline does):

- `kernels.body`: kinematics, mass matrix, gravity/Coriolis, ground contact, passive torques,
  the torque-to-generalized-force map, the block solve;
- `kernels.neural`: the BVP neurons of Eq. 1 and the sensory feedback (A1);
- `kernels.control`: the push, phi_c, the posture gates and torque (Eq. 2), active torques;
- `kernels.events`: contact and touchdown events, gait summaries, the fall check.

The array layouts (state, discrete state `D`, experiment inputs `EXP`) are declared in
`kernels.layout`. Every name of those modules is re-exported here, so ``eq.Kin`` and
``eq.D`` keep working.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from .body import (  # noqa: F401  (re-exported)
    Kin,
    centre_of_mass,
    gravity_coriolis,
    ground_generalized,
    ground_reaction,
    joint_generalized,
    mass_matrix,
    passive_torques,
    solve_mass_block,
    terrain,
)
from .control import (  # noqa: F401
    active_torques,
    ankle_levels,
    phi_c,
    posture_gates,
    posture_torque,
    push_force,
)
from .events import events, fall_check, friction_peak, time_summaries  # noqa: F401
from .layout import (  # noqa: F401
    CPG_COORDS,
    D_NAMES,
    EXP,
    EXP_NAMES,
    GLOBAL_SLOTS,
    LEG_SLOTS,
    N_DISC,
    N_NEURON,
    D,
    S,
    initial_discrete,
)
from .neural import neuron_outputs, neurons, sensory_feedback  # noqa: F401
from .ops import (  # noqa: F401
    ONSET_EPS,
    TINY,
    Num,
    cos,
    cosine,
    let,
    lets,
    relu,
    select,
    sin,
    sincos,
    sincos_poly,
    step,
)
from .params import ParamView, Variant  # noqa: F401

RK4_ORDER = 4  # the declared order of `rk4_step` (tests/test_mechanics.py measures it)


@dataclass(frozen=True)
class Ctx:
    """What a walker's step reads besides its state and discrete state: its parameters `p`,
    experiment inputs `e`, the compile-time switches `v`, the wiring, and the mass-matrix
    solver (the block elimination unless replaced, as the reference replaces it)."""

    p: ParamView
    e: list
    v: Variant
    weights: tuple
    solve: Callable | None = None


# ---------------------------------------------------------------------------------------------
# The right-hand side


def body_forces(s: list, t: Num, d: list, c: Ctx) -> tuple:
    """Mass matrix and total generalized force Q for state `s` at time `t` (s)."""
    p, e, v = c.p, c.e, c.v
    q, qd, u = s[0:6], s[6:12], s[12:28]
    k = Kin(q, qd, p)
    pm = mass_matrix(k, p, v)
    gc = gravity_coriolis(k, qd, p)
    fg = ground_reaction(k, d, p, e, v)
    qg = ground_generalized(k, fg, p)
    trp = passive_torques(q, qd, p)
    y = neuron_outputs(u)
    gate_a, gate_b = lets(posture_gates(u, k, t, d, p, v, e))
    target = let(phi_c(t, e, p, d))
    t_bsp = (
        posture_torque(q[2] - q[3], qd[2] - qd[3], gate_a, target, p, v),
        posture_torque(q[4] - q[5], qd[4] - qd[5], gate_b, target, p, v),
    )
    tr = active_torques(q, qd, y, fg, t_bsp, p, v, lets(list(ankle_levels(t, e))))
    qj = joint_generalized(trp, tr)
    qv = [gc[n] + qg[n] + qj[n] for n in range(6)]
    qv[0] = qv[0] + push_force(t, e)
    qv = lets(qv)
    return pm, qv, y


def rhs(s: list, t: Num, d: list, c: Ctx) -> list:
    """ds/dt of the full 44-dimensional state (m/s, rad/s, m/s^2, rad/s^2, 1/s)."""
    pm, qv, y = body_forces(s, t, d, c)
    acc = (c.solve or solve_mass_block)(pm, qv)
    fb = lets(sensory_feedback(s[0:6], c.p, s[6:12]))
    du, dv = neurons(s[12:28], s[28:44], y, fb, c.p, c.v, c.weights)
    return list(s[6:12]) + list(acc) + du + dv


def rk4_step(s: list, t: Num, dt: Num, d: list, c: Ctx, f: Callable = rhs) -> list:
    """One classical RK4 step of the vector field `f` (`rhs` by default). The discrete state
    and the time-dependent inputs (push, phi_c, latched gates) are held at their values at
    the step's start `t`, so an onset on a step boundary acts from exactly that step (the
    body itself is autonomous)."""
    k1 = f(s, t, d, c)
    s2 = lets([s[n] + 0.5 * dt * k1[n] for n in range(len(s))])
    k2 = f(s2, t, d, c)
    s3 = lets([s[n] + 0.5 * dt * k2[n] for n in range(len(s))])
    k3 = f(s3, t, d, c)
    s4 = lets([s[n] + dt * k3[n] for n in range(len(s))])
    k4 = f(s4, t, d, c)
    h = dt / 6.0
    return lets([s[n] + h * (k1[n] + 2.0 * k2[n] + 2.0 * k3[n] + k4[n]) for n in range(len(s))])


def cpg_reset(s: list, t: Num, e: list, d: list) -> list:
    """The CPG-reset strategy (Yamasaki, Nomura & Sato 2003; docs/MODEL.md): at each leg A
    touchdown from onset on (`events` has just set t_td_a to t), the CPG's neurons 1-12 (u
    and v) move the fraction cpg_reset of the way to the limit cycle's state at that
    touchdown (the reset_* inputs); 0 leaves the state bitwise as it is, 1 is a full
    reset."""
    hit = step(TINY - abs(d[D["t_td_a"]] - t)) * step(t - e[EXP["onset"]] + ONSET_EPS)
    r = let(e[EXP["cpg_reset"]] * hit)
    s = list(s)
    for name in CPG_COORDS:
        k = S[name]
        s[k] = s[k] + r * (e[EXP[f"reset_{name}"]] - s[k])
    return lets(s)


def full_step(s: list, d: list, dt: Num, c: Ctx, h_fall: Num, integrate: Callable = rk4_step):
    """Events, one step of `integrate` (RK4; the benchmark's scipy peer passes its own, same
    signature), then the fall check. Returns (state, discrete state)."""
    p, e = c.p, c.e
    t = d[D["t"]]
    d = events(s, t, p, e, d, c.v)
    d = time_summaries(d, dt, e, t, s[6])
    if c.v.friction == "on":
        d = friction_peak(s, t, p, e, d, c.v)
    if c.v.cpg_reset == "on":
        s = cpg_reset(s, t, e, d)
    s = integrate(s, t, dt, d, c)
    t1 = t + dt
    d[D["t"]] = t1
    fallen, diverged = lets(fall_check(s, p, h_fall, e, d, c.v))
    newly = (
        let(fallen + diverged - (fallen * diverged))
        * (1.0 - d[D["fallen"]])
        * (1.0 - d[D["diverged"]])
    )
    d[D["t_fall"]] = select(newly * (1.0 - diverged), t1, d[D["t_fall"]])
    d[D["fallen"]] = select(newly * (1.0 - diverged), 1.0, d[D["fallen"]])
    d[D["diverged"]] = select(newly * diverged, 1.0, d[D["diverged"]])
    return s, lets(d)
