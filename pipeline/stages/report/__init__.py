"""The report stage: one HTML page per dataset, with a contents list and one section per
question (the paper's experiment, robustness over phi_m, the onset phase, the perturbation
kinds, the controller policies, the boundary walkers, outcomes, provenance).

`write_report` only reads: the Parquet dataset, its provenance, and the Fig. 3 walkers the
sweep traced (``_fig3.parquet``). Robustness is a probability over the onset phases: per
condition (every swept axis but the force and the phase,
`analysis.thresholds.condition_columns`) it reports survival curves with Wilson intervals and
f50 with an interval that takes the onset phase as the sampling unit (`analysis.phases`;
non-monotone curves are named), and the figures are drawn once per
combination of the swept facet axes (model reading, window, ``params.*``): nothing is
pooled. Every figure has a caption (what, over what, what a band is, which config and
model) and alt text; one colour keeps one meaning on the whole page (`style`); the page
references its PNG/SVG files by relative path and needs no network.

Modules: `page` (write_report and the page), `push` (the push figures), `kinds`
(perturbation kinds and controller policies), `paper` (the seed's Fig. 3), `tables`,
`style` (sections, colours, the figure record, the text-collision check).
"""

from pipeline.analysis.thresholds import largest_survived
from pipeline.stages.report.page import default_report_dir, write_report
from pipeline.stages.report.style import TEXT_OVERLAPS, text_overlaps
from pipeline.stages.report.tables import (
    facet_columns,
    replay_command,
    summary_table,
    threshold_pivot,
)

__all__ = [
    "TEXT_OVERLAPS",
    "default_report_dir",
    "facet_columns",
    "largest_survived",
    "replay_command",
    "summary_table",
    "text_overlaps",
    "threshold_pivot",
    "write_report",
]
