"""`flexwalk simulate`: one walker, described by its axis values, traced from t = 0
(`pipeline.stages.trace.simulate_one`, the sweep's own translation), and its trace written
as Parquet with the run's summary as provenance."""

from __future__ import annotations

import json

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline import __version__
from pipeline.stages.trace import MAX_TRACE_BYTES, simulate_one, trace_frame

__all__ = ["MAX_TRACE_BYTES", "simulate_one", "trace_frame", "write_trace"]


def write_trace(trace: pd.DataFrame, summary: dict, path) -> None:
    """The trace as Parquet, with the run's summary (model, push, dt) as provenance in the
    schema metadata under b"flexwalk" (columns: docs/SCHEMA.md, "Traces")."""
    table = pa.Table.from_pandas(trace, preserve_index=False)
    prov = {"flexwalk_version": __version__, "summary": summary}
    meta = {**(table.schema.metadata or {}), b"flexwalk": json.dumps(prov, default=str).encode()}
    pq.write_table(table.replace_schema_metadata(meta), path)
