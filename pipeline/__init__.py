"""flexwalk's pipeline, read from its folder names.

- `axes` (the one list of axes) and `scenario` (a walker's row -> kernel inputs): the
  description of an experiment, shared by everything below.
- `stages/`: a sweep's flow, config -> warmup -> run (conditions, trace, fig3) -> classify
  -> store -> report.
- `tools/`: single-walker and study tools beside the flow (simulate, replay, cycle,
  neutral, calibrate, bench, compare).
- `analysis/`: estimators over finished datasets (they never integrate).
- `cli/`: the `flexwalk` command, on top.
"""

__version__ = "0.2.0"
