"""The neural system: the 16 Bonhoeffer-van der Pol neurons of Eq. 1 and the sensory
feedback F_i of (A1). Neuron numbers are the seed's, 1-based, in the wiring; the named
0-based indices below address the state's u and y lists.
"""

from __future__ import annotations

import numpy as np

from .layout import N_NEURON
from .ops import Num, lets, relu
from .params import Params, ParamView, Reading, Variant

# 0-based indices of the seed's neurons (Fig. 2): leg A 1-6, leg B 7-12, posture 13-16
HIP_FLEX_A, HIP_EXT_A, KNEE_FLEX_A, KNEE_EXT_A, ANKLE_A = 0, 1, 2, 3, 4
HIP_FLEX_B, HIP_EXT_B, KNEE_FLEX_B, KNEE_EXT_B, ANKLE_B = 6, 7, 8, 9, 10
POSTURE_13, POSTURE_14, POSTURE_15, POSTURE_16 = 12, 13, 14, 15


def neuron_outputs(u: list) -> list[Num]:
    """y_i = f(u_i)."""
    return lets([relu(ui) for ui in u])


def sensory_feedback(q: list, p: ParamView, qd: list | None = None) -> list[Num]:
    """F_i of (A1), times the feedback gain: thigh-angle feedback to the hip neurons; and,
    given the rates `qd`, a hip-speed sense into the posture neurons (not in the seed: its
    "turning perturbations into the equilibrium angle", a lead): fb_speed_13 (fb_speed_14)
    per m/s of hip speed above v_post into neurons 13 and 15 (14 and 16), 0 by default."""
    fa = relu(-q[2]) - relu(-q[4])
    fb = -fa
    out: list[Num] = [0.0] * N_NEURON
    out[HIP_FLEX_A], out[HIP_EXT_A] = p.fb_gain * fa, p.fb_gain * fb
    out[HIP_FLEX_B], out[HIP_EXT_B] = p.fb_gain * fb, p.fb_gain * fa
    if qd is not None:
        dv = qd[0] - p.v_post
        out[POSTURE_13] = out[POSTURE_15] = p.fb_speed_13 * dv
        out[POSTURE_14] = out[POSTURE_16] = p.fb_speed_14 * dv
    return out


def neurons(u: list, w: list, y: list, fb: list, p: ParamView, v: Variant, weights) -> tuple:
    """du/dt, dv/dt of the 16 BVP neurons (Eq. 1), in 1/s."""
    inputs: list[Num] = [0.0] * N_NEURON
    for i, j, wij in weights:
        src, dst = (i, j) if v.weight_direction == "from_i_to_j" else (j, i)
        inputs[dst - 1] = inputs[dst - 1] + wij * y[src - 1]
    # reciprocals of the time constants once, then multiplications only
    inv = lets(
        [
            1.0 / p.tau,
            1.0 / p.tau_p,
            1.0 / (p.tau * p.posture_time_scale),
            1.0 / (p.tau_p * p.posture_time_scale),
            1.0 / (p.tau_14 * p.posture_time_scale),
            1.0 / (p.tau_p_14 * p.posture_time_scale),
        ]
    )
    du, dv = [], []
    for n in range(N_NEURON):
        tonic = p.u0
        if n in (POSTURE_14, POSTURE_16):
            r_tau, r_taup, tonic = inv[4], inv[5], p.u0 + p.u0_14
        elif n in (POSTURE_13, POSTURE_15):
            r_tau, r_taup, tonic = inv[2], inv[3], p.u0 + p.u0_13
        else:
            r_tau, r_taup = inv[0], inv[1]
        un = u[n]
        du.append((un - w[n] - un * un * un * (1.0 / 3.0) + inputs[n] + tonic + fb[n]) * r_tau)
        dv.append((un + p.a - p.b_bvp * w[n]) * r_taup)
    return lets(du), lets(dv)


def neural_rest_state(
    p: Params, variant: Variant, weights: tuple, q: list
) -> tuple[np.ndarray, np.ndarray]:
    """The 16 neurons' fixed point (u, v; dimensionless) with the body held at posture `q`:
    every du/dt = dv/dt = 0 of Eq. 1 with the sensory feedback (A1) of that posture. v
    follows from u (v = (u + a) / b); u solves the remaining 16 equations (scipy's hybrid
    Powell method from u = 0). Raises ValueError if no fixed point is found."""
    # deferred: loads scipy
    from scipy.optimize import fsolve

    pv = ParamView(p.vector())
    fb = sensory_feedback(q, pv)

    def residual(u: np.ndarray) -> np.ndarray:
        v = (u + p.a) / p.b_bvp
        du, _ = neurons(list(u), list(v), list(np.maximum(u, 0.0)), fb, pv, variant, weights)
        return np.array(du, dtype=float) * p.tau

    u, info, ok, msg = fsolve(residual, np.zeros(N_NEURON), full_output=True, xtol=1e-13)
    if ok != 1 or np.max(np.abs(residual(u))) > 1e-10:
        raise ValueError(f"no neural rest state found: {msg}")
    return u, (u + p.a) / p.b_bvp


def initial_state(reading: Reading) -> np.ndarray:
    """The full start state vector of `reading` (`Start.state`), its neurons at rest where
    its start asks for it."""
    p = reading.params

    def rest(q: list) -> tuple[np.ndarray, np.ndarray]:
        return neural_rest_state(p, reading.variant, reading.weights, q)

    return reading.start.state(p, rest)
