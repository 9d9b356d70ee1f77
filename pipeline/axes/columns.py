"""The dataset's columns: the outputs after the axis columns, and the explicit Parquet
schema with units in the field metadata."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from pipeline.axes.dynamic import dataset_axes

if TYPE_CHECKING:
    import pyarrow as pa


@dataclass(frozen=True)
class Column:
    """One output column of the dataset: its Arrow type by name (`arrow_type`)."""

    name: str
    dtype: str  # "float64", "int64", "bool", "string" or "outcome" (dictionary-coded)
    unit: str
    doc: str


OUTCOME_TYPE = "outcome"  # the outcome labels, dictionary-coded (int8 codes)


def arrow_type(name: str) -> pa.DataType:
    """The Arrow type of a column type name (pyarrow loads here, when a schema is built)."""
    # deferred: loads pyarrow
    import pyarrow as pa

    if name == OUTCOME_TYPE:
        return pa.dictionary(pa.int8(), pa.string())
    return pa.bool_() if name == "bool" else pa.type_for_alias(name)


# Written after the axis columns, in this order.
OUTPUTS: tuple[Column, ...] = (
    Column("onset_s", "float64", "s", "absolute push onset time"),
    Column("outcome", OUTCOME_TYPE, "", "walking, fell_forward, fell_backward, stopped, diverged"),
    Column("t_fall_s", "float64", "s", "fall time (NaN if none)"),
    Column("recovered", "bool", "", "walking and back on the steady step rhythm"),
    Column("recovery_time_s", "float64", "s", "last off-rhythm step after onset"),
    Column("distance_m", "float64", "m", "hip x travelled over the run"),
    Column("mean_speed_mps", "float64", "m/s", "mean hip speed after the push ends"),
    Column("n_steps", "int64", "", "alternating steps after the push ends"),
    Column("step_period_s", "float64", "s", "mean step period after the push ends"),
    Column("knee_at_bsp_mean_rad", "float64", "rad", "mean knee angle at touchdowns"),
    Column("knee_at_bsp_last_rad", "float64", "rad", "knee angle at the last touchdown"),
    Column("min_hip_height_m", "float64", "m", "lowest hip height of the run"),
    Column(
        "t_end_s",
        "float64",
        "s",
        "time at the end of the run (the fall, the horizon, or the early exit)",
    ),
    Column("settled", "bool", "", "retired early: back on the limit cycle (early exit)"),
    Column(
        "steps_to_fall",
        "float64",
        "",
        "steps on the perturbation before the fall: touchdowns from onset on (on rough "
        "ground from the first on it), a run of broken touchdowns (same leg, off the "
        "rhythm by more than [classify] break_tol, or not ahead) counted once; for a walker "
        "that did not fall, to the end of its run (censored there)",
    ),
    Column(
        "touchdowns_to_fall",
        "float64",
        "",
        "every touchdown of either leg from onset to the fall or the end (the count "
        "steps_to_fall refines, kept to show how much the definition matters)",
    ),
    Column(
        "phase_shift",
        "float64",
        "cycles",
        "a recovered walker's leg-A touchdown phase against its own condition's walker "
        "(the unperturbed one, or under a lasting condition its twin without the "
        "transients; positive: advanced), in [-0.5, 0.5); NaN if not recovered or the "
        "condition has no cycle",
    ),
    Column(
        "friction_ratio_peak",
        "float64",
        "1",
        "the largest |F_t| / F_n the ground supplied after onset, on a foot loaded with at "
        "least 5 % of body weight (the friction coefficient a real ground would need; the "
        "model's has no limit); NaN unless [settings] friction_check = true",
    ),
    Column(
        "slip_m",
        "float64",
        "m",
        "distance the feet's contact anchors slid along the ground after onset (0 on the "
        "unlimited ground: params.mu_g = inf and no slippery patch)",
    ),
    Column("slip_steps", "int64", "", "stances after onset in which the foot slipped"),
    Column(
        "rcof_peak",
        "float64",
        "1",
        "required coefficient of friction: the largest |F_t| / F_n after onset on a foot "
        "carrying at least 30 % of body weight, at each step's start; NaN if none was, or "
        "if the walker's ground is unlimited and [settings] friction_check is off",
    ),
    Column(
        "rcof_above_frac",
        "float64",
        "1",
        "fraction of that loaded contact time (either foot) with |F_t| / F_n above 0.8",
    ),
)
WALKER_ID = Column("walker_id", "int64", "", "row of the sweep's walker table")


def schema(axis_names: list[str] | tuple[str, ...]) -> pa.Schema:
    """The explicit Parquet schema of a sweep's dataset, units in the field metadata."""
    # deferred: loads pyarrow
    import pyarrow as pa

    fields = [_field(WALKER_ID.name, WALKER_ID.dtype, WALKER_ID.unit, WALKER_ID.doc)]
    for a in dataset_axes(axis_names):
        fields.append(_field(a.column, a.dtype, a.unit, a.doc))
        if a.over_pi_column:
            fields.append(_field(a.over_pi_column, "float64", "pi rad", f"{a.column} / pi"))
    fields += [_field(c.name, c.dtype, c.unit, c.doc) for c in OUTPUTS]
    return pa.schema(fields)


def _field(name: str, dtype: str, unit: str, doc: str) -> pa.Field:
    # deferred: loads pyarrow
    import pyarrow as pa

    return pa.field(name, arrow_type(dtype), metadata={"unit": unit, "doc": doc})
