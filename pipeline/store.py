"""Parquet dataset: one row per walker, part files written atomically, a manifest for resume.

Layout of an output directory::

    part-00000.parquet ...   one per chunk; pd.read_parquet(dir) reads them all
    _manifest.json           config hash and the chunks done (hidden from readers by its '_')
    _fig3.parquet            the report's Fig. 3 walkers, traced (hidden likewise)

Every part is written with the explicit schema of `pipeline.axes.schema` (units in the field
metadata) and carries the sweep's provenance in its schema metadata under b"flexwalk".
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

MANIFEST = "_manifest.json"


class StoreError(RuntimeError):
    """The output directory cannot take this sweep (e.g. it holds another config's results)."""


def part_name(chunk: int) -> str:
    return f"part-{chunk:05d}.parquet"


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _write_table(path: Path, table: pa.Table, provenance: dict) -> Path:
    """Write `table` with `provenance` in its metadata to a temporary name, fsync, rename."""
    meta = dict(table.schema.metadata or {})
    meta[b"flexwalk"] = json.dumps(provenance, sort_keys=True).encode()
    table = table.replace_schema_metadata(meta)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    pq.write_table(table, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def write_part(
    out: Path, chunk: int, df: pd.DataFrame, provenance: dict, schema: pa.Schema | None = None
) -> Path:
    """Write one chunk's rows (with the explicit `schema`, if given) atomically."""
    if schema is not None and list(df.columns) != schema.names:
        raise StoreError(f"chunk {chunk}: columns {list(df.columns)} != schema {schema.names}")
    table = pa.Table.from_pandas(df, schema=schema, preserve_index=False)
    return _write_table(out / part_name(chunk), table, provenance)


FIG3 = "_fig3.parquet"


def has_fig3(out: str | Path) -> bool:
    return (Path(out) / FIG3).is_file()


def write_fig3(out: str | Path, df: pd.DataFrame, provenance: dict) -> Path:
    """The Fig. 3 walkers' traces (one row per sample), beside the parts, hidden by '_'."""
    return _write_table(
        Path(out) / FIG3, pa.Table.from_pandas(df, preserve_index=False), provenance
    )


def read_fig3(out: str | Path) -> pd.DataFrame | None:
    p = Path(out) / FIG3
    return pd.read_parquet(p) if p.is_file() else None


def read_manifest(out: Path) -> dict | None:
    p = out / MANIFEST
    if not p.is_file():
        return None
    return json.loads(p.read_text())


def write_manifest(out: Path, manifest: dict) -> None:
    _atomic_write_bytes(out / MANIFEST, json.dumps(manifest, indent=1, sort_keys=True).encode())


def prepare(out: Path, config_sha: str, n_chunks: int, overwrite: bool) -> set[int]:
    """Create or reopen `out`; return the chunks already done. Refuse a different config;
    with `overwrite`, start afresh whatever the directory holds."""
    man = read_manifest(out) if out.exists() else None
    if out.exists() and any(out.iterdir()) and man is None and not overwrite:
        raise StoreError(f"{out}: exists and is not a flexwalk dataset; use --overwrite")
    if man is not None and (man["config_sha256"] != config_sha or man["n_chunks"] != n_chunks):
        if not overwrite:
            raise StoreError(
                f"{out}: holds results of a different config, model reading or kernel code "
                f"(sha256 {man['config_sha256'][:12]}); "
                "use --overwrite to replace them"
            )
        man = None
    if overwrite:
        man = None
    if man is None:
        out.mkdir(parents=True, exist_ok=True)
        for f in [*out.glob("*.parquet"), out / FIG3]:
            if f.is_file():
                f.unlink()
        for f in out.glob(".*.tmp-*"):
            f.unlink()
        man = {"config_sha256": config_sha, "n_chunks": n_chunks, "done": []}
        write_manifest(out, man)
    for f in out.glob(".*.tmp-*"):  # left by a writer killed mid-write
        f.unlink()
    done = {c for c in man["done"] if (out / part_name(c)).is_file()}
    return done


def mark_done(out: Path, chunk: int) -> None:
    man = read_manifest(out)
    assert man is not None
    man["done"] = sorted(set(man["done"]) | {chunk})
    write_manifest(out, man)


def read_dataset(out: str | Path) -> pd.DataFrame:
    """All rows, sorted by walker_id."""
    df = pd.read_parquet(out)
    return df.sort_values("walker_id", kind="stable").reset_index(drop=True)


def provenance(out: str | Path) -> dict:
    """The provenance stored in the dataset's first part."""
    parts = sorted(Path(out).glob("part-*.parquet"))
    if not parts:
        raise StoreError(f"{out}: no part files")
    meta = pq.read_schema(parts[0]).metadata or {}
    return json.loads(meta[b"flexwalk"])
