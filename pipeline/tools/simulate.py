"""`flexwalk simulate`'s output: the trace of one walker (traced from t = 0 by
`pipeline.stages.trace.simulate_one`, the sweep's own translation) written as Parquet, with
the run's summary as provenance."""

from __future__ import annotations

import json

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline import __version__


def write_trace(trace: pd.DataFrame, summary: dict, path) -> None:
    """The trace as Parquet, with the run's summary (model, push, dt) as provenance in the
    schema metadata under b"flexwalk" (columns: docs/SCHEMA.md, "Traces")."""
    table = pa.Table.from_pandas(trace, preserve_index=False)
    prov = {"flexwalk_version": __version__, "summary": summary}
    meta = {**(table.schema.metadata or {}), b"flexwalk": json.dumps(prov, default=str).encode()}
    pq.write_table(table.replace_schema_metadata(meta), path)
