"""The one table of experiment axes and dataset columns.

Each `Axis` says once: its name in a sweep config, unit, dtype, bounds, default, the kernel
input it feeds, its dataset column and its report label. Config validation, the kernel
inputs (`run.py`), the dataset columns, the explicit Parquet schema (`store.py`) and the
report's grouping all read this table. Any model parameter is an axis too: ``params.<name>``
for every field of `kernels.params.Params`, with that field's unit and bounds.

A new perturbation kind is one `Axis` row here (with `perturbation`, `directions` and
`lasts`), its experiment input in `kernels.layout.EXP_NAMES`, and its physics in `kernels/`;
`pipeline.scenario` turns the row into kernel inputs for every tool. A new output column is
one `Column` row plus the metric that fills it (`run.run_chunk`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import pyarrow as pa

from kernels.layout import REST_OF_RUN_S
from kernels.params import DEFAULT_READING, PARAM_FIELDS, PI, Params
from kernels.validate import bounds_text, within

INF = math.inf
PARAM_PREFIX = "params."
WEIGHT_PREFIX = "weights."  # weights.<i>-><j>: the weight of the connection from i to j


def _is_nan(x: Any) -> bool:
    return isinstance(x, float) and math.isnan(x)


@dataclass(frozen=True)
class Axis:
    """One experiment axis: what a walker may differ in."""

    name: str  # key in [axes] and [[walkers]]
    unit: str
    label: str  # report label, with unit
    default: Any  # value when the axis is not swept (None: the model reading's own)
    column: str  # dataset column
    kind: str = "float"  # "float" | "angle" (rad; '0.05pi' strings, *_over_pi alias) | "model"
    # | "choice" (one of `choices`, a string column)
    exp: str | None = None  # kernel experiment input it feeds (kernels.layout.EXP_NAMES)
    param: str | None = None  # or the model parameter it overrides (kernels.params.Params)
    weight: tuple[int, int] | None = None  # or the connection (from, to) whose weight it sets
    lo: float = -INF
    hi: float = INF
    lo_open: bool = False
    hi_open: bool = False
    doc: str = ""
    choices: tuple[str, ...] = ()  # kind "choice": the allowed values
    # an unset value (NaN) takes this other axis's value (`scenario.resolve_follows`)
    follows: str | None = None
    # a perturbation kind this axis sizes (the analysis's `perturbation` column), its size
    # |value - default| in the axis's unit, and the names of its + and - sides (() : none)
    perturbation: str | None = None
    directions: tuple[str, ...] = ()
    # the axis that holds how long the perturbation lasts after onset (None: to the end of
    # the run); a perturbation that outlasts the horizon never lets the walker settle
    lasts: str | None = None
    waits: bool = False  # a window after onset that early exit always waits out
    # under this perturbation the walker has no limit cycle to settle on (random ground)
    periodic: bool = True
    # settle coordinates (`kernels.layout.SETTLE_COORDS`) that are not periodic under this
    # perturbation (a ramp: the hip climbs), left out of its cycle's early-exit distance
    drifts: tuple[str, ...] = ()
    controller: bool = False  # an input of the phi_c controller (calibrate may search it)
    integer: bool = False  # whole numbers only; {count = n} is 0 .. n - 1
    # a sampling unit (the onset phase, the terrain seed): an outcome is a probability over
    # its values, never a condition of its own
    sampling_unit: bool = False
    strategy: str = ""  # the strategy this axis switches on ("reset": phase resetting)

    @property
    def dtype(self) -> pa.DataType:
        return pa.string() if self.kind in ("model", "choice") else pa.float64()

    @property
    def is_text(self) -> bool:
        """A string column (a model name or a choice), not a number."""
        return self.kind in ("model", "choice")

    def check(self, x: float) -> str | None:
        """None if `x` is a valid value, else the problem."""
        if self.kind == "choice":
            return None if x in self.choices else f"must be one of {list(self.choices)}, got {x!r}"
        if _is_nan(x) and _is_nan(self.default):  # an axis whose default NaN means 'unset'
            return None
        if not within(x, self.lo, self.hi, self.lo_open, self.hi_open):
            return f"must be {bounds_text(self.lo, self.hi, self.lo_open, self.hi_open)}, got {x:g}"
        if self.integer and x != math.floor(x):
            return f"must be a whole number, got {x:g}"
        return None

    @property
    def over_pi_column(self) -> str | None:
        """Angles also get a column in multiples of pi."""
        return f"{self.name}_over_pi" if self.kind == "angle" else None

    @property
    def columns(self) -> tuple[str, ...]:
        return (self.column,) + ((self.over_pi_column,) if self.over_pi_column else ())


# The push experiment of the paper (Section 3), plus the model reading.
AXES: tuple[Axis, ...] = (
    Axis(
        "force_N",
        "N",
        "push force (N)",
        0.0,
        "force_N",
        exp="force",
        doc="horizontal hip push, forward positive",
        perturbation="push",
        directions=("forward", "backward"),
        lasts="push_duration_s",
    ),
    Axis(
        "onset_phase",
        "1",
        "onset phase (gait cycle)",
        0.0,
        "onset_phase",
        lo=0.0,
        hi=1.0,
        hi_open=True,
        doc="push onset as a fraction of the stride after leg A's touchdown",
        sampling_unit=True,
    ),
    Axis(
        "push_duration_s",
        "s",
        "push duration (s)",
        0.5,
        "push_duration_s",
        exp="duration",
        lo=0.0,
        lo_open=True,
        doc="how long the push lasts",
        waits=True,
    ),
    Axis(
        "phi_m",
        "rad",
        "φ_m (π rad)",
        Params().phi_normal,
        "phi_m_rad",
        kind="angle",
        exp="phi_m",
        lo=-PI,
        hi=PI,
        doc="knee equilibrium angle phi_c during the window after onset",
        strategy="knee",
        lasts="window_s",
    ),
    Axis(
        "window_s",
        "s",
        "φ_m window (s)",
        2.0,
        "window_s",
        exp="window",
        lo=0.0,
        doc="how long phi_c = phi_m after onset",
        waits=True,
        strategy="knee",
    ),
    Axis(
        "model",
        "",
        "model reading",
        DEFAULT_READING,
        "model",
        kind="model",
        doc="model reading (kernels/models/NAME.toml or a path)",
    ),
    # perturbation kinds beside the push, all from the push's onset (docs/SCHEMA.md)
    Axis(
        "sustained_force_N",
        "N",
        "sustained force (N)",
        0.0,
        "sustained_force_N",
        exp="sustained",
        doc="constant horizontal hip force from onset on (wind), forward positive",
        perturbation="sustained_force",
        directions=("forward", "backward"),
    ),
    Axis(
        "ankle_scale",
        "1",
        "ankle torque level",
        1.0,
        "ankle_scale",
        lo=0.0,
        doc="factor on the ankle torque level alpha of `ankle_side` from onset (impairment < 1)",
        perturbation="ankle_impairment",
        lasts="ankle_duration_s",
    ),
    Axis(
        "ankle_side",
        "",
        "impaired ankle",
        "both",
        "ankle_side",
        kind="choice",
        choices=("A", "B", "both"),
        doc="which ankle `ankle_scale` applies to: A, B or both",
    ),
    Axis(
        "ankle_duration_s",
        "s",
        "ankle change duration (s)",
        REST_OF_RUN_S,
        "ankle_duration_s",
        exp="ankle_duration",
        lo=0.0,
        lo_open=True,
        doc="how long the ankle change lasts (1e9: the rest of the run)",
    ),
    Axis(
        "slope_rad",
        "rad",
        "slope (rad)",
        0.0,
        "slope_rad",
        lo=-0.3,
        hi=0.3,
        doc="a ramp from the hip's position at onset on, uphill positive",
        perturbation="slope",
        directions=("uphill", "downhill"),
        drifts=("x2",),
    ),
    Axis(
        "step_height_m",
        "m",
        "step height (m)",
        0.0,
        "step_height_m",
        lo=-0.2,
        hi=0.2,
        doc="a step of the ground `step_distance_m` ahead of the hip at onset, up positive",
        perturbation="step",
        directions=("up", "down"),
    ),
    Axis(
        "step_distance_m",
        "m",
        "step distance (m)",
        0.5,
        "step_distance_m",
        lo=0.0,
        lo_open=True,
        doc="how far ahead of the hip at onset the step is",
    ),
    # rough ground (Byl & Tedrake 2009): a new random level every terrain_step_m from
    # terrain_distance_m ahead of the hip at onset on, for the rest of the run
    Axis(
        "terrain_sigma_m",
        "m",
        "rough ground σ (m)",
        0.0,
        "terrain_sigma_m",
        exp="rough_sigma",
        lo=0.0,
        hi=0.2,
        doc="rough ground: the standard deviation of its levels (0: level ground)",
        perturbation="rough_terrain",
        periodic=False,
    ),
    Axis(
        "terrain_step_m",
        "m",
        "rough ground level length (m)",
        0.3,
        "terrain_step_m",
        exp="rough_step",
        lo=0.01,
        hi=10.0,
        doc="rough ground: a new level every this far",
    ),
    Axis(
        "terrain_seed",
        "1",
        "terrain seed",
        0.0,
        "terrain_seed",
        exp="rough_seed",
        lo=0.0,
        hi=1e6,
        integer=True,
        doc="rough ground: which random ground (a whole number; {count = n} is 0 .. n - 1)",
        sampling_unit=True,
    ),
    Axis(
        "terrain_distance_m",
        "m",
        "rough ground start (m)",
        0.5,
        "terrain_distance_m",
        lo=0.0,
        hi=10.0,
        doc="rough ground: how far ahead of the hip at onset it starts",
    ),
    # phase resetting, the knee strategy's rival (Yamasaki, Nomura & Sato 2003)
    Axis(
        "cpg_reset",
        "1",
        "CPG reset",
        0.0,
        "cpg_reset",
        exp="cpg_reset",
        lo=0.0,
        hi=1.0,
        doc="at each leg A touchdown from onset on, the CPG (neurons 1-12) moves this fraction "
        "of the way to the limit cycle's state at touchdown (0: none, 1: a full reset)",
        strategy="reset",
    ),
    # the controller: the paper's open-loop window, or phi_c from the body speed (seed's outlook)
    Axis(
        "phi_c_policy",
        "",
        "φ_c policy",
        "window",
        "phi_c_policy",
        kind="choice",
        choices=("window", "speed"),
        doc="window: phi_m for window_s after onset (the paper's); speed: at each BSP "
        "phi_c = phi_normal - speed_gain (v - v_ref), clamped",
        strategy="policy",
    ),
    Axis(
        "speed_gain",
        "rad s/m",
        "speed gain (rad per m/s)",
        0.0,
        "speed_gain",
        lo=-5.0,
        hi=5.0,
        exp="speed_gain",
        doc="speed policy: rad of phi_c per m/s of hip speed",
        controller=True,
    ),
    Axis(
        "speed_gain_slow",
        "rad s/m",
        "speed gain below v_ref (rad per m/s)",
        math.nan,
        "speed_gain_slow",
        lo=-5.0,
        hi=5.0,
        exp="speed_gain_slow",
        follows="speed_gain",
        doc="speed policy: the gain while the body is slower than v_ref (NaN: speed_gain)",
        controller=True,
    ),
    Axis(
        "speed_tau_s",
        "s",
        "speed estimate's time constant (s)",
        0.0,
        "speed_tau_s",
        lo=0.0,
        hi=10.0,
        exp="speed_tau",
        doc="speed policy: > 0, v is the hip speed low-passed with this time constant "
        "(a leaky-integrator sensor); 0: the mean over the last step",
        controller=True,
    ),
    Axis(
        "v_ref_mps",
        "m/s",
        "reference speed (m/s)",
        0.0,
        "v_ref_mps",
        lo=0.0,
        doc="speed policy: the speed with phi_c = phi_normal; 0: the steady gait's",
        controller=True,
    ),
    Axis(
        "phi_c_min",
        "rad",
        "φ_c lower clamp (π rad)",
        -0.1 * PI,
        "phi_c_min_rad",
        kind="angle",
        exp="phi_c_min",
        lo=-PI,
        hi=PI,
        doc="speed policy: the clamp's floor",
        controller=True,
    ),
    Axis(
        "phi_c_max",
        "rad",
        "φ_c upper clamp (π rad)",
        0.085 * PI,
        "phi_c_max_rad",
        kind="angle",
        exp="phi_c_max",
        lo=-PI,
        hi=PI,
        doc="speed policy: the clamp's ceiling (below phi_f = 0.088 pi of `walking`)",
        controller=True,
    ),
)


AXIS = {a.name: a for a in AXES}
# the column of the onset phase: the sampling unit of every robustness estimate
PHASE = AXIS["onset_phase"].column
DEFAULTS = {a.name: a.default for a in AXES}


def param_axis(name: str) -> Axis:
    """The axis ``params.<name>`` over a model parameter; KeyError if there is none."""
    f = PARAM_FIELDS[name]
    lo, hi, lo_open, hi_open = f.metadata["bounds"]
    unit = f.metadata["unit"]
    return Axis(
        f"{PARAM_PREFIX}{name}",
        unit,
        f"{name} ({unit})",
        None,
        f"{PARAM_PREFIX}{name}",
        param=name,
        lo=lo,
        hi=hi,
        lo_open=lo_open,
        hi_open=hi_open,
        doc=f.metadata["doc"],
    )


def weight_axis(key: str) -> Axis:
    """The axis ``weights.<i>-><j>`` over one connection's weight (Eq. 1's w_ij), a kernel
    input over `kernels.params.WEIGHT_PATTERN`; KeyError naming what to do otherwise."""
    import re

    from kernels.params import WEIGHT_PATTERN

    m = re.fullmatch(r"\s*(\d+)\s*->\s*(\d+)\s*", key)
    if not m:
        raise KeyError(f'{key!r}: a weight axis reads weights."i->j" (from neuron i to j)')
    ij = (int(m.group(1)), int(m.group(2)))
    if ij not in WEIGHT_PATTERN:
        raise KeyError(
            f"{ij[0]}->{ij[1]}: not a connection of the kernel's pattern "
            "(kernels/params.py WEIGHT_PATTERN, the seed's and the shipped readings'); add it "
            "there to sweep it (one compile), or give it in a reading's [weights]"
        )
    name = f"{WEIGHT_PREFIX}{ij[0]}->{ij[1]}"
    return Axis(
        name,
        "",
        f"w {ij[0]}→{ij[1]}",
        None,
        name,
        weight=ij,
        doc=f"weight of the connection from neuron {ij[0]} to {ij[1]} (Eq. 1); replaces the "
        "reading's (0: none)",
    )


def is_dynamic(name: str) -> bool:
    """An axis (or column) made on demand, ``params.<field>`` or ``weights.<i>-><j>``, not a
    row of `AXES`."""
    return str(name).startswith((PARAM_PREFIX, WEIGHT_PREFIX))


def get_axis(name: str) -> Axis:
    """Any axis by name: a row of `AXES`, ``params.<field>`` or ``weights.<i>-><j>``."""
    if name.startswith(PARAM_PREFIX):
        return param_axis(name[len(PARAM_PREFIX) :])
    if name.startswith(WEIGHT_PREFIX):
        return weight_axis(name[len(WEIGHT_PREFIX) :])
    return AXIS[name]


def perturbation_axes() -> tuple[Axis, ...]:
    """The axes that size a perturbation kind, in table order."""
    return tuple(a for a in AXES if a.perturbation)


def phi_normal_default() -> float:
    """The normal knee angle phi_c (rad): the default of phi_m."""
    return AXIS["phi_m"].default


@dataclass(frozen=True)
class Column:
    """One output column of the dataset."""

    name: str
    dtype: pa.DataType
    unit: str
    doc: str


OUTCOME_TYPE = pa.dictionary(pa.int8(), pa.string())

# Written after the axis columns, in this order.
OUTPUTS: tuple[Column, ...] = (
    Column("onset_s", pa.float64(), "s", "absolute push onset time"),
    Column("outcome", OUTCOME_TYPE, "", "walking, fell_forward, fell_backward, stopped, diverged"),
    Column("t_fall_s", pa.float64(), "s", "fall time (NaN if none)"),
    Column("recovered", pa.bool_(), "", "walking and back on the steady step rhythm"),
    Column("recovery_time_s", pa.float64(), "s", "last off-rhythm step after onset"),
    Column("distance_m", pa.float64(), "m", "hip x travelled over the run"),
    Column("mean_speed_mps", pa.float64(), "m/s", "mean hip speed after the push ends"),
    Column("n_steps", pa.int64(), "", "alternating steps after the push ends"),
    Column("step_period_s", pa.float64(), "s", "mean step period after the push ends"),
    Column("knee_at_bsp_mean_rad", pa.float64(), "rad", "mean knee angle at touchdowns"),
    Column("knee_at_bsp_last_rad", pa.float64(), "rad", "knee angle at the last touchdown"),
    Column("min_hip_height_m", pa.float64(), "m", "lowest hip height of the run"),
    Column(
        "t_end_s",
        pa.float64(),
        "s",
        "time at the end of the run (the fall, the horizon, or the early exit)",
    ),
    Column("settled", pa.bool_(), "", "retired early: back on the limit cycle (early exit)"),
    Column(
        "steps_to_fall",
        pa.float64(),
        "",
        "touchdowns of either leg from onset to the fall; for a walker that did not fall, "
        "to the end of its run (censored there: the outcome is not a fall)",
    ),
    Column(
        "phase_shift",
        pa.float64(),
        "cycles",
        "a recovered walker's leg-A touchdown phase against the unperturbed walker's "
        "(positive: advanced), in [-0.5, 0.5); NaN if not recovered",
    ),
    Column(
        "friction_ratio_peak",
        pa.float64(),
        "1",
        "the largest |F_t| / F_n the ground supplied after onset, on a foot loaded with at "
        "least 5 % of body weight (the friction coefficient a real ground would need; the "
        "model's has no limit); NaN unless [settings] friction_check = true",
    ),
)
WALKER_ID = Column("walker_id", pa.int64(), "", "row of the sweep's walker table")


def dataset_axes(axis_names: list[str] | tuple[str, ...]) -> list[Axis]:
    """The axes of a sweep in column order: the fixed rows, then its ``params.*`` and
    ``weights.*`` axes."""
    fixed = [a for a in AXES]
    params = sorted(n for n in axis_names if n.startswith(PARAM_PREFIX))
    weights = sorted(n for n in axis_names if n.startswith(WEIGHT_PREFIX))
    return (
        fixed
        + [param_axis(n[len(PARAM_PREFIX) :]) for n in params]
        + [weight_axis(n[len(WEIGHT_PREFIX) :]) for n in weights]
    )


def schema(axis_names: list[str] | tuple[str, ...]) -> pa.Schema:
    """The explicit Parquet schema of a sweep's dataset, units in the field metadata."""
    fields = [_field(WALKER_ID.name, WALKER_ID.dtype, WALKER_ID.unit, WALKER_ID.doc)]
    for a in dataset_axes(axis_names):
        fields.append(_field(a.column, a.dtype, a.unit, a.doc))
        if a.over_pi_column:
            fields.append(_field(a.over_pi_column, pa.float64(), "pi rad", f"{a.column} / pi"))
    fields += [_field(c.name, c.dtype, c.unit, c.doc) for c in OUTPUTS]
    return pa.schema(fields)


def _field(name: str, dtype: pa.DataType, unit: str, doc: str) -> pa.Field:
    return pa.field(name, dtype, metadata={"unit": unit, "doc": doc})


def sampling_units() -> tuple[str, ...]:
    """The columns over which an outcome is a probability (`Axis.sampling_unit`)."""
    return tuple(a.column for a in AXES if a.sampling_unit)


def axis_columns(df_columns) -> list[str]:
    """The dataset columns that are experiment axes (over-pi duplicates left out)."""
    dyn = [c for c in df_columns if is_dynamic(c)]
    cols = [a.column for a in AXES] + dyn
    return [c for c in cols if c in df_columns]


def label(column: str) -> str:
    """Report label of a dataset column."""
    for a in AXES:
        if a.column == column:
            return a.label
    if is_dynamic(column):
        return get_axis(column).label
    return column


__all__ = ["AXES", "AXIS", "Axis", "Column", "OUTPUTS", "PI", "get_axis", "schema"]
