"""Lookups over the axis table, and the axes made on demand: ``params.<field>`` for every
`kernels.params.Params` field and ``weights.<i>-><j>`` for every connection of the kernel's
pattern."""

from __future__ import annotations

import re
from collections.abc import Mapping

from kernels.blocks import policy
from kernels.params import PARAM_FIELDS, WEIGHT_PATTERN
from pipeline.axes.axis import PARAM_PREFIX, WEIGHT_PREFIX, Axis
from pipeline.axes.table import AXES

AXIS = {a.name: a for a in AXES}
# the column of the onset phase: the sampling unit of every robustness estimate
PHASE = AXIS["onset_phase"].column
# the push's columns, for the figures that lay them out (the push is every report's first kind)
FORCE = AXIS["force_N"].column
DURATION = AXIS["push_duration_s"].column
DEFAULTS = {a.name: a.default for a in AXES}
# the controller's choice: which φ_c policy (`kernels.blocks.policy`) a walker runs
POLICY = next(a for a in AXES if a.strategy == "policy")


def policy_of(cond: Mapping) -> policy.Policy:
    """The φ_c policy of a condition or walker (its policy column; the default where it
    has none)."""
    return policy.by_name(str(cond.get(POLICY.column, POLICY.default)))


def policy_label(cond: Mapping) -> str | None:
    """A condition's policy in words from its own inputs (their axes' columns, the axis
    defaults where it sets none); None for a policy without a label (the window's, which
    the report names by its φ_m)."""
    q = policy_of(cond)
    if q.label is None:
        return None
    names = {i.name for i in q.block.inputs}
    mine = [a for a in AXES if a.exp in names]
    values = {a.exp: float(cond.get(a.column, a.default)) for a in mine}
    return q.label(values, {a.exp for a in mine if a.column in cond})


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
