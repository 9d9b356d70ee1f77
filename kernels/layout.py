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

from typing import Any

import numpy as np

from .blocks import FAR_M, NEVER_S, REST_OF_RUN_S, Block, Input, concat, policy  # noqa: F401
from .blocks.biped import BIPED
from .blocks.body import BODY, CONTACT
from .blocks.cpg import CPG_COORDS, GATE  # noqa: F401 (re-exported)
from .blocks.fall import FALL
from .blocks.forces import FORCES
from .blocks.gait import EARLY_EXIT, GAIT, SETTLE_STATE
from .blocks.reset import RESET
from .blocks.terrain import TERRAIN

N_BODY = len(BIPED.coords)
N_NEURON = BIPED.neurons
N_STATE = 2 * N_BODY + 2 * N_NEURON  # q, qdot, u, v

Q_NAMES = BIPED.q_names
STATE_NAMES: tuple[str, ...] = (
    Q_NAMES
    + tuple(f"d{n}" for n in Q_NAMES)
    + tuple(f"u{i}" for i in range(1, N_NEURON + 1))
    + tuple(f"v{i}" for i in range(1, N_NEURON + 1))
)
S = {n: k for k, n in enumerate(STATE_NAMES)}
U0 = S["u1"]  # first neuron potential
V0 = S["v1"]  # first accommodation
HIP_X, HIP_Y = S[BIPED.hip_x], S[BIPED.hip_y]  # the hip's columns (m)
HIP_VX = S[f"d{BIPED.hip_x}"]  # its horizontal speed (m/s)

HELD_S = 1e8  # s: a duration at or above this is 'the rest of the run' (report text)
MAX_STEPS = 2**31 - 1  # RK4 steps one kernel call may take (the kernel counts in int32)


def is_held(x: Any) -> Any:
    """True where a duration or window (s) means 'the rest of the run'."""
    return np.asarray(x, dtype=float) >= HELD_S


# The concerns' blocks (`kernels.blocks`), in row order: each declares its experiment
# inputs, section inputs, discrete slots and the slots early exit compares
BLOCKS: tuple[Block, ...] = (
    FORCES,
    BODY,
    CONTACT,
    TERRAIN,
    GATE,
    policy.SELECT,
    *(q.block for q in policy.POLICIES),
    RESET,
    GAIT,
    EARLY_EXIT,
    FALL,
)
# Experiment inputs per walker, then the section inputs (the same for every walker of one
# limit cycle: the Taichi backend passes each distinct row once per call, a table)
WALKER_INPUTS = concat(BLOCKS, "inputs")
EXP_NAMES: tuple[str, ...] = tuple(i.name for i in WALKER_INPUTS)
N_EXP_WALKER = len(EXP_NAMES)
# Early exit compares these state coordinates with the limit cycle's on its section (leg A
# touchdown) ... and the controllers' own states, discrete slots: a walker settles only once
# its controller has settled too
SETTLE_COORDS = SETTLE_STATE
SETTLE_DISC: tuple[str, ...] = concat(BLOCKS, "settle")
SECTION_INPUTS = (
    tuple(Input(f"ref_{n}", 0.0, "the cycle's section state") for n in SETTLE_COORDS + SETTLE_DISC)
    + tuple(
        Input(f"inv_{n}", 0.0, "1 / its scale (0: ignored)") for n in SETTLE_COORDS + SETTLE_DISC
    )
    + concat(BLOCKS, "section")
)
EXP_NAMES = EXP_NAMES + tuple(i.name for i in SECTION_INPUTS)
SECTION_NAMES = EXP_NAMES[N_EXP_WALKER:]
EXP = {n: k for k, n in enumerate(EXP_NAMES)}
EXP_DEFAULTS = {i.name: i.default for i in WALKER_INPUTS + SECTION_INPUTS}  # 'no push'
assert len(EXP) == len(EXP_NAMES), "an experiment input declared twice"

# Discrete state slots: per leg (`LEG_SLOTS`, one of each per leg) and global
LEG_SLOTS: tuple[str, ...] = tuple(n for n, _ in concat(BLOCKS, "leg_slots"))
GLOBAL_SLOTS: tuple[str, ...] = tuple(n for n, _ in concat(BLOCKS, "slots"))
D_NAMES = tuple(f"{s}_{leg}" for leg in "ab" for s in LEG_SLOTS) + GLOBAL_SLOTS
D = {n: k for k, n in enumerate(D_NAMES)}
N_DISC = len(D_NAMES)
assert len(D) == N_DISC, "a discrete slot declared twice"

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


class _BodyViews(_Columns):
    """The described body's semantic views (`blocks.biped.BIPED`) over rows that start
    with the state (states, packed rows, traces)."""

    @property
    def hip_x(self) -> np.ndarray:
        """Hip x (m)."""
        return self._a[..., HIP_X]

    @property
    def hip_height(self) -> np.ndarray:
        """Hip height (m) above the level ground's zero."""
        return self._a[..., HIP_Y]

    @property
    def hip_vx(self) -> np.ndarray:
        """Hip horizontal speed (m/s)."""
        return self._a[..., HIP_VX]

    def thigh(self, leg: str) -> np.ndarray:
        """Leg `leg`'s ("a", "b") thigh angle (rad from the downward vertical)."""
        return self._a[..., S[BIPED.leg(leg).thigh]]

    def shank(self, leg: str) -> np.ndarray:
        """Leg `leg`'s shank angle (rad from the downward vertical)."""
        return self._a[..., S[BIPED.leg(leg).shank]]

    def knee(self, leg: str) -> np.ndarray:
        """Leg `leg`'s knee angle (rad, flexion positive): thigh - shank."""
        return self.thigh(leg) - self.shank(leg)

    def posture(self, leg: str) -> tuple[np.ndarray, np.ndarray]:
        """The potentials of the posture neurons that gate leg `leg`'s knee (Eq. 2)."""
        i, j = BIPED.leg(leg).posture
        return self._a[..., S[f"u{i}"]], self._a[..., S[f"u{j}"]]

    @property
    def knee_a(self) -> np.ndarray:
        """Knee angle of leg A (rad, flexion positive); a trace's knee_a_rad."""
        return self.knee("a")

    @property
    def knee_b(self) -> np.ndarray:
        return self.knee("b")


class StateView(_BodyViews):
    """Named view of states (N, 44): ``x1``..``x6``, ``dx1``.., ``u1``.., ``v1``.."""

    _index = S

    @property
    def q(self) -> np.ndarray:
        return self._a[..., :N_BODY]

    @property
    def u(self) -> np.ndarray:
        return self._a[..., U0 : U0 + N_NEURON]


class DiscView(_Columns):
    """Named view of discrete states (N, N_DISC), by `D_NAMES`."""

    _index = D


class PackedView(_BodyViews):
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
