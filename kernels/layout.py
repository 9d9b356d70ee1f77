"""The kernel's array layouts, named once, and thin named views over them.

The kernel works on flat float64 rows for speed (SIMD lanes, ndarrays). Everything outside
`kernels/` reads them through the names declared here, never through column numbers:

- a *state* row (`N_STATE` = 44): q = x1..x6 (hip x, hip y in m; thigh A, shank A, thigh B,
  shank B angles in rad from the downward vertical, forward positive), their rates
  dx1..dx6, the neuron potentials u1..u16 and the accommodations v1..v16;
- a *discrete* row (`N_DISC`): what changes only at events (contact, anchors, touchdown
  times, gate latches) and the per-walker summaries, see `D_NAMES`;
- an *experiment* row (`EXP_NAMES`): the per-walker push and modulation inputs;
- a *packed* row (`NX` = state + discrete): what the kernel keeps per walker, and what a
  trace sample or a warm-start snapshot holds.

`StateView`, `DiscView` and `PackedView` give attribute access (``view.t_td_a``,
``view.knee_a``) over a (N, columns) array without copying it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

N_BODY = 6
N_NEURON = 16
N_STATE = 2 * N_BODY + 2 * N_NEURON  # q, qdot, u, v

Q_NAMES = ("x1", "x2", "x3", "x4", "x5", "x6")
STATE_NAMES: tuple[str, ...] = (
    Q_NAMES
    + tuple(f"d{n}" for n in Q_NAMES)
    + tuple(f"u{i}" for i in range(1, N_NEURON + 1))
    + tuple(f"v{i}" for i in range(1, N_NEURON + 1))
)
S = {n: k for k, n in enumerate(STATE_NAMES)}
U0 = S["u1"]  # first neuron potential
V0 = S["v1"]  # first accommodation

# Named sentinels of the experiment inputs: times and places that no run reaches.
NEVER_S = 1e9  # s: an onset (or an early-exit start) that never comes
REST_OF_RUN_S = 1e9  # s: a duration or a window that outlasts any horizon
FAR_M = 1e9  # m: a terrain feature (ramp, step) that no walker reaches
HELD_S = 1e8  # s: a duration at or above this is 'the rest of the run' (report text)
MAX_STEPS = 2**31 - 1  # RK4 steps one kernel call may take (the kernel counts in int32)


def is_held(x: Any) -> Any:
    """True where a duration or window (s) means 'the rest of the run'."""
    return np.asarray(x, dtype=float) >= HELD_S


# Experiment inputs per walker
EXP_NAMES: tuple[str, ...] = (
    "force",  # N, horizontal push on the hip, forward positive
    "onset",  # s, push onset (also the start of the phi_m window)
    "duration",  # s, push duration
    "phi_m",  # rad, knee equilibrium angle during the window
    "window",  # s, length of the phi_m window
    "t_stat",  # s, summaries of the steady part start here
    "step_ref",  # s, reference step period for the recovery test (0: none)
    "recover_tol",  # 1, relative step-period tolerance of the recovery test
    "settle_from",  # s, early exit: leg A touchdowns from this time on are compared
    "settle_eps",  # 1, early exit: scaled distance from the cycle's section state (0: off)
    "settle_k",  # early exit: retire after this many consecutive close touchdowns
    "sustained",  # N, constant horizontal hip force from onset on (head- or tailwind)
    "gust",  # N, periodic gusts from onset on: this hip force for the first half of each period
    "gust_period",  # s, the gusts' period
    "ankle_a",  # 1, ankle torque level of leg A (x alpha_l) in [onset, onset + ankle_duration)
    "ankle_b",  # 1, of leg B (x alpha_r)
    "ankle_duration",  # s, how long the ankle change lasts (REST_OF_RUN_S: the rest of the run)
    "slope_x",  # m, the ramp starts here (ground x)
    "slope_sin",  # 1, sin of the ramp's angle (uphill positive)
    "slope_cos",  # 1, its cos
    "step_x",  # m, a step of the ground here
    "step_h",  # m, its height (up positive)
    "rough_x",  # m, rough ground from here on (ground x)
    "rough_sigma",  # m, the standard deviation of its levels (0: level)
    "rough_step",  # m, a new level every this far
    "rough_seed",  # an integer: which random ground
    "cpg_reset",  # 1, at each leg A touchdown after onset the CPG moves this far to reset_*
    "policy",  # 0: phi_c from the phi_m window (the paper's); 1: from the body speed
    "speed_gain",  # rad per m/s: phi_c = phi_normal - speed_gain (v - v_ref) at each BSP
    "speed_gain_slow",  # rad per m/s: the gain used instead while v < v_ref
    "speed_tau",  # s: > 0, v is the hip speed low-passed with this time constant; 0: the step's
    "v_ref",  # m/s, the speed policy's reference speed
    "phi_c_min",  # rad, the speed policy's clamp
    "phi_c_max",  # rad
    "friction_check",  # 1: measure the friction ratio (`Variant.friction`); 0: not
    "patch_mu",  # 1, friction coefficient of the slippery patch (`Variant.contact_friction`)
    "patch_x",  # m, the patch starts here (ground x)
    "patch_end",  # m, and ends here
    "break_tol",  # 1, a touchdown this far (relative) off step_ref is a broken step
)
# Early exit compares these state coordinates with the limit cycle's on its section (leg A
# touchdown): the body but hip x (which is not periodic) and the neuron potentials ...
SETTLE_COORDS = (
    Q_NAMES[1:] + tuple(f"d{n}" for n in Q_NAMES) + tuple(f"u{i}" for i in range(1, N_NEURON + 1))
)
# ... and the speed controller's own state, discrete slots (phi_cmd as this touchdown set it,
# rad; the filtered speed, m/s): a walker settles only once its controller has settled too
SETTLE_DISC = ("phi_cmd", "v_filt")
N_EXP_WALKER = len(EXP_NAMES)  # the inputs above are per walker; those below per section
# The CPG's state on the limit cycle at leg A's touchdown (neurons 1-12: u and v), the
# target of the CPG-reset strategy
CPG_COORDS = tuple(f"u{i}" for i in range(1, 13)) + tuple(f"v{i}" for i in range(1, 13))
EXP_NAMES = (
    EXP_NAMES
    + tuple(f"ref_{n}" for n in SETTLE_COORDS + SETTLE_DISC)  # the cycle's section state
    + tuple(f"inv_{n}" for n in SETTLE_COORDS + SETTLE_DISC)  # 1 / scale of each (0: ignored)
    + tuple(f"reset_{n}" for n in CPG_COORDS)  # the CPG reset's target
)
# The section inputs (ref_*, inv_*, reset_*) are the same for every walker of one limit cycle:
# the Taichi backend passes each distinct row once per call (a table), not once per walker.
SECTION_NAMES = EXP_NAMES[N_EXP_WALKER:]
EXP = {n: k for k, n in enumerate(EXP_NAMES)}
EXP_DEFAULTS = {  # 'no push': what an unnamed input means
    "force": 0.0,
    "onset": NEVER_S,
    "duration": 0.0,
    "phi_m": 0.0,
    "window": 0.0,
    "t_stat": 0.0,
    "step_ref": 0.0,
    "recover_tol": 0.05,
    "settle_from": NEVER_S,
    "settle_eps": 0.0,
    "settle_k": 1e9,
    "sustained": 0.0,
    "gust": 0.0,
    "gust_period": 1.0,
    "ankle_a": 1.0,
    "ankle_b": 1.0,
    "ankle_duration": REST_OF_RUN_S,
    "slope_x": FAR_M,
    "slope_sin": 0.0,
    "slope_cos": 1.0,
    "step_x": FAR_M,
    "step_h": 0.0,
    "rough_x": FAR_M,
    "rough_sigma": 0.0,
    "rough_step": 0.3,
    "rough_seed": 0.0,
    "cpg_reset": 0.0,
    "policy": 0.0,
    "speed_gain": 0.0,
    "speed_gain_slow": 0.0,  # pipeline.scenario resolves an unset one to speed_gain
    "speed_tau": 0.0,
    "v_ref": 0.0,
    "phi_c_min": -3.141592653589793,
    "phi_c_max": 3.141592653589793,
    "friction_check": 0.0,
    "patch_mu": math.inf,
    "patch_x": FAR_M,
    "patch_end": FAR_M,
    "break_tol": 0.3,
    **{f"ref_{n}": 0.0 for n in SETTLE_COORDS + SETTLE_DISC},
    **{f"inv_{n}": 0.0 for n in SETTLE_COORDS + SETTLE_DISC},
    **{f"reset_{n}": 0.0 for n in CPG_COORDS},
}

# Discrete state slots. Per leg: contact flag, anchor x/y, last touchdown, last lift-off,
# gate latch, its set time, the previous value of the latch's trigger signal, and the rough
# ground's level under the ankle at the step's start (m; `body.rough_level`, drawn once a step).
# `slipped`: 1 once the anchor has slid in this stance (`events.ground_grip`).
LEG_SLOTS = ("contact", "ax", "ay", "t_td", "t_lo", "latch", "t_set", "prev", "rough", "slipped")
GLOBAL_SLOTS = (
    "last_leg",  # 0 = A, 1 = B, -1 none
    "t_last_td",  # s
    "n_td_a",
    "n_td_b",
    "n_alt",  # alternating touchdowns after t_stat
    "n_same",  # same-leg repeats after t_stat
    "step_sum",  # s
    "step_sumsq",  # s^2
    "knee_n",
    "knee_sum",  # rad
    "knee_sumsq",  # rad^2
    "knee_last",  # rad
    "hip_min",  # m
    "x_start",  # m
    "x_stat",  # m, hip x at t_stat
    "t_stat_reached",  # s
    "ds_time",  # s, double support after t_stat
    "air_time",  # s, flight after t_stat
    "stat_time",  # s
    "t_last_bad",  # s, last touchdown off the reference rhythm
    "fallen",
    "diverged",
    "t_fall",  # s, NaN-free: -1 when no fall
    "t",  # s, current time
    "n_close",  # consecutive leg A touchdowns near the cycle's section state
    "settled",  # 1: back on the limit cycle, retired as walking (early exit)
    "last_dist",  # 1, scaled distance at the last leg A touchdown after settle_from
    "x_last_td",  # m, hip x at the last touchdown (either leg)
    "v_step",  # m/s, hip speed over the last step (touchdown to touchdown)
    "phi_cmd",  # rad, the speed policy's phi_c, set at each touchdown (BSP)
    "cmd_set",  # 1 once phi_cmd holds a measured step
    "v_filt",  # m/s, the hip speed low-passed with time constant speed_tau (every step)
    "friction_peak",  # 1, the largest |F_t| / F_n since onset (`events.friction_peak`)
    "slip_m",  # m, distance the anchors slid since onset (`events.ground_grip`)
    "slip_steps",  # stances with any slip since onset
    "rcof_peak",  # 1, largest |F_t| / F_n on a foot with >= RCOF_LOAD of body weight
    "rcof_n",  # steps with a foot so loaded (each foot counts)
    "rcof_above",  # of those, steps whose ratio exceeds RCOF_LIMIT
    "pert_steps",  # steps on the perturbation (`events.perturbed_steps`)
    "in_break",  # 1: the last of them was broken (a stumble goes on)
)
D_NAMES = tuple(f"{s}_{leg}" for leg in "ab" for s in LEG_SLOTS) + GLOBAL_SLOTS
D = {n: k for k, n in enumerate(D_NAMES)}
N_DISC = len(D_NAMES)

NX = N_STATE + N_DISC
PACKED_NAMES = STATE_NAMES + D_NAMES


def initial_discrete(x_hip: float, t0: float = 0.0) -> np.ndarray:
    """Discrete state of a walker that has never touched down (hip at `x_hip` m, time t0 s)."""
    d = np.zeros(N_DISC)
    for leg in "ab":
        d[D[f"t_td_{leg}"]] = -1e3
        d[D[f"t_lo_{leg}"]] = -1e3
        d[D[f"t_set_{leg}"]] = -1e3
    d[D["last_leg"]] = -1.0
    d[D["t_last_td"]] = -1e3
    d[D["knee_last"]] = 0.0
    d[D["hip_min"]] = 1e3
    d[D["x_start"]] = x_hip
    d[D["x_stat"]] = x_hip
    d[D["t_stat_reached"]] = t0
    d[D["t_last_bad"]] = -1e3
    d[D["t_fall"]] = -1.0
    d[D["t"]] = t0
    d[D["last_dist"]] = -1.0
    return d


class _Columns:
    """Named columns of a (N, k) array (or a single row of k values); no copy."""

    _index: dict[str, int] = {}

    def __init__(self, values: Any):
        self._a = np.asarray(values)
        if self._a.shape[-1] != len(self._index):
            raise ValueError(
                f"{type(self).__name__}: expected {len(self._index)} columns, "
                f"got shape {self._a.shape}"
            )

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("_") or name not in self._index:
            raise AttributeError(name)
        return self._a[..., self._index[name]]

    def __getitem__(self, name: str) -> np.ndarray:
        return self._a[..., self._index[name]]

    @property
    def array(self) -> np.ndarray:
        return self._a


class StateView(_Columns):
    """Named view of states (N, 44): ``x1``..``x6``, ``dx1``.., ``u1``.., ``v1``.."""

    _index = S

    @property
    def q(self) -> np.ndarray:
        return self._a[..., :N_BODY]

    @property
    def u(self) -> np.ndarray:
        return self._a[..., U0 : U0 + N_NEURON]

    @property
    def knee_a(self) -> np.ndarray:
        """Knee angle of leg A (rad, flexion positive): x3 - x4."""
        return self.x3 - self.x4

    @property
    def knee_b(self) -> np.ndarray:
        return self.x5 - self.x6


class DiscView(_Columns):
    """Named view of discrete states (N, N_DISC), by `D_NAMES`."""

    _index = D


class PackedView(_Columns):
    """Named view of packed rows (state then discrete), as in traces and snapshots."""

    _index = {n: k for k, n in enumerate(PACKED_NAMES)}

    @property
    def state(self) -> np.ndarray:
        return self._a[..., :N_STATE]

    @property
    def disc(self) -> np.ndarray:
        return self._a[..., N_STATE:]

    @property
    def s(self) -> StateView:
        return StateView(self.state)

    @property
    def d(self) -> DiscView:
        return DiscView(self.disc)


def pack(states: np.ndarray, disc: np.ndarray) -> np.ndarray:
    """Packed rows (N, NX) from states (N, 44) and discrete states (N, N_DISC)."""
    return np.concatenate([states, disc], axis=-1)
