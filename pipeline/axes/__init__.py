"""The one table of experiment axes (`table`), what an axis says (`axis`), the lookups and
the axes made on demand (`dynamic`), and the dataset columns (`columns`).

Each `Axis` says once: its name in a sweep config, unit, dtype, bounds, default, the kernel
input it feeds, its dataset column and its report label. Config validation, the kernel
inputs (`pipeline.scenario`), the dataset columns, the explicit Parquet schema
(`columns.schema`, written by `stages.store`) and the report's grouping all read this table. Any model parameter is an axis too: ``params.<name>``
for every field of `kernels.params.Params`, with that field's unit and bounds.

A new perturbation kind is one `Axis` row in `table.py` (with `perturbation`, `directions`
and `lasts`), its experiment input in `kernels.layout.EXP_NAMES`, and its physics in
`kernels/`; `pipeline.scenario` turns the row into kernel inputs for every tool. A new
output column is one `Column` row in `columns.py` plus the metric that fills it
(`stages.run.run_chunk`).
"""

from pipeline.axes.axis import INF, PARAM_PREFIX, WEIGHT_PREFIX, Axis
from pipeline.axes.columns import OUTCOME_TYPE, OUTPUTS, WALKER_ID, Column, schema
from pipeline.axes.dynamic import (
    AXIS,
    DEFAULTS,
    DURATION,
    FORCE,
    PHASE,
    POLICY,
    axis_columns,
    dataset_axes,
    get_axis,
    is_dynamic,
    label,
    param_axis,
    perturbation_axes,
    phi_normal_default,
    policy_label,
    policy_of,
    sampling_units,
    weight_axis,
)
from pipeline.axes.table import AXES

__all__ = [
    "AXES",
    "AXIS",
    "DEFAULTS",
    "INF",
    "OUTCOME_TYPE",
    "OUTPUTS",
    "PARAM_PREFIX",
    "DURATION",
    "FORCE",
    "PHASE",
    "POLICY",
    "WALKER_ID",
    "WEIGHT_PREFIX",
    "Axis",
    "Column",
    "axis_columns",
    "dataset_axes",
    "get_axis",
    "is_dynamic",
    "label",
    "param_axis",
    "perturbation_axes",
    "phi_normal_default",
    "policy_label",
    "policy_of",
    "sampling_units",
    "schema",
    "weight_axis",
]
