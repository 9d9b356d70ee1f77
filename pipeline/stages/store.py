"""Parquet dataset: one row per walker, part files written atomically, a manifest for resume.

Layout of an output directory::

    part-00000.parquet ...   one per chunk; pd.read_parquet(dir) reads them all
    _manifest.json           config hash and the chunks done (hidden from readers by its '_')
    _fig3.parquet            the report's Fig. 3 walkers, traced (hidden likewise)
    _boundary.parquet        the walkers nearest each paper condition's f50, traced

Every part is written with the explicit schema of `pipeline.axes.schema` (units in the field
metadata) and carries the sweep's provenance in its schema metadata under b"flexwalk".
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pipeline.stages.files import (
    LOCK,
    TAKEOVER,
    StoreError,
    _atomic_write_bytes,
    _busy,
    _file_sha256,
    _fsync_dir,
    _lock_holder,
    _tmp_name,
)

MANIFEST = "_manifest.json"


def part_name(chunk: int) -> str:
    return f"part-{chunk:05d}.parquet"


def _write_table(path: Path, table: pa.Table, provenance: dict) -> Path:
    """Write `table` with `provenance` in its metadata to a temporary name, fsync, rename."""
    meta = dict(table.schema.metadata or {})
    meta[b"flexwalk"] = json.dumps(provenance, sort_keys=True).encode()
    table = table.replace_schema_metadata(meta)
    tmp = _tmp_name(path)
    try:
        pq.write_table(table, tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:  # pyarrow's carry no errno or file name: give them back
        tmp.unlink(missing_ok=True)
        m = re.search(r"\[Errno (\d+)\] ([^.:\n]+)", str(e))
        code = e.errno or (int(m.group(1)) if m else None)
        raise OSError(code, e.strerror or (m.group(2) if m else str(e)), str(path)) from e
    return path


def write_part(
    out: Path, chunk: int, df: pd.DataFrame, provenance: dict, schema: pa.Schema | None = None
) -> Path:
    """Write one chunk's rows (with the explicit `schema`, if given) atomically."""
    if schema is not None and list(df.columns) != schema.names:
        raise StoreError(f"chunk {chunk}: columns {list(df.columns)} != schema {schema.names}")
    table = pa.Table.from_pandas(df, schema=schema, preserve_index=False)
    return _write_table(out / part_name(chunk), table, provenance)


FIG3 = "_fig3.parquet"  # the report's Fig. 3 walkers, traced (hidden from readers by '_')
BOUNDARY = "_boundary.parquet"  # the report's boundary walkers, traced (hidden likewise)


def _write_hidden(out: str | Path, name: str, df: pd.DataFrame, provenance: dict) -> Path:
    """A traced table (one row per sample) beside the parts, atomically, with its size and
    sha256 in the manifest's ``sidecars`` (as each part's are in ``parts``)."""
    table = pa.Table.from_pandas(df, preserve_index=False)
    path = _write_table(Path(out) / name, table, provenance)
    man = read_manifest(Path(out))
    if man is not None:
        rec = {"bytes": path.stat().st_size, "sha256": _file_sha256(path)}
        write_manifest(Path(out), {**man, "sidecars": {**man.get("sidecars", {}), name: rec}})
    return path


def sidecar_problem(out: str | Path, name: str) -> str | None:
    """Why the sidecar `name` of dataset `out` is not intact (its manifest record differs),
    or None: intact, absent, or from before sidecars were checksummed."""
    p = Path(out) / name
    rec = ((read_manifest(Path(out)) or {}).get("sidecars") or {}).get(name)
    if rec is None or not p.is_file():
        return None
    if p.stat().st_size != rec.get("bytes") or _file_sha256(p) != rec.get("sha256"):
        return "corrupt (its size or sha256 differs from the manifest's)"
    return None


def _read_hidden(out: str | Path, name: str) -> pd.DataFrame | None:
    p = Path(out) / name
    problem = sidecar_problem(out, name)
    if problem:
        raise StoreError(f"{p}: {problem}; run the sweep again with the same --out to recompute it")
    return pd.read_parquet(p) if p.is_file() else None


def _intact(out: str | Path, name: str) -> bool:
    return (Path(out) / name).is_file() and sidecar_problem(out, name) is None


def has_fig3(out: str | Path) -> bool:
    """Is the Fig. 3 sidecar there and intact? (A damaged one is computed again.)"""
    return _intact(out, FIG3)


def write_fig3(out: str | Path, df: pd.DataFrame, provenance: dict) -> Path:
    return _write_hidden(out, FIG3, df, provenance)


def read_fig3(out: str | Path) -> pd.DataFrame | None:
    return _read_hidden(out, FIG3)


def has_boundary(out: str | Path) -> bool:
    """Is the boundary-walkers sidecar there and intact?"""
    return _intact(out, BOUNDARY)


def write_boundary(out: str | Path, df: pd.DataFrame, provenance: dict) -> Path:
    return _write_hidden(out, BOUNDARY, df, provenance)


def read_boundary(out: str | Path) -> pd.DataFrame | None:
    return _read_hidden(out, BOUNDARY)


class Interrupted:
    """What the last interrupted sweep had done, for the CLI's one-line message."""

    last: str | None = None


# besides part-NNNNN.parquet and .*.tmp-* files
OURS_FIXED = (MANIFEST, LOCK, LOCK + TAKEOVER, FIG3, BOUNDARY)


def _is_ours(p: Path) -> bool:
    n = p.name
    return p.is_file() and (
        n in OURS_FIXED
        or (n.startswith("part-") and n.endswith(".parquet") and n[5:-8].isdigit())
        or (n.startswith(".") and ".tmp-" in n)
    )


def _foreign(out: Path) -> list[Path]:
    return sorted(p for p in out.iterdir() if not _is_ours(p)) if out.is_dir() else []


# The dataset format this flexwalk writes; a manifest without one is format 1 (flexwalk
# 0.1: its step sums included the warm-up's, CHANGELOG.md). Newer formats are refused.
FORMAT_VERSION = 2


def read_manifest(out: Path) -> dict | None:
    p = Path(out) / MANIFEST
    if not p.is_file():
        return None
    try:
        man = json.loads(p.read_text())
        if not isinstance(man, dict) or not isinstance(man.get("done"), list):
            raise ValueError("no 'done' list")
    except (ValueError, UnicodeDecodeError) as e:
        raise StoreError(
            f"{p}: corrupt manifest ({e}); move the directory away or remove it to start afresh"
        ) from None
    fmt = man.get("format_version", 1)
    if not isinstance(fmt, int) or fmt > FORMAT_VERSION:
        raise StoreError(
            f"{p}: format_version {fmt!r}, written by a newer flexwalk (this one reads up to "
            f"{FORMAT_VERSION}); upgrade flexwalk to read it"
        )
    return man


def write_manifest(out: Path, manifest: dict) -> None:
    _atomic_write_bytes(out / MANIFEST, json.dumps(manifest, indent=1, sort_keys=True).encode())
    _fsync_dir(out)


def _refuse_foreign(out: Path) -> None:
    foreign = _foreign(out)
    if foreign:
        raise StoreError(
            f"{out}: holds files flexwalk did not write ({foreign[0].name}"
            f"{f' and {len(foreign) - 1} more' if len(foreign) > 1 else ''}); "
            "choose another --out"
        )


def check_writable(out: str | Path) -> None:
    """Read-only checks before any work: another live writer, a corrupt manifest, files that
    flexwalk did not write. Raises StoreError."""
    out = Path(out)
    if not out.exists():
        return
    holder = _lock_holder(out)
    if holder is not None:
        raise _busy(out, holder)
    read_manifest(out)
    _refuse_foreign(out)


def _part_problem(out: Path, chunk: int, rec: dict | None) -> str | None:
    """Why the part of `chunk` is not intact, or None."""
    p = out / part_name(chunk)
    if not p.is_file():
        return "missing"
    if rec is None:
        return "not in the manifest's checksums"
    if p.stat().st_size != rec.get("bytes"):
        return f"truncated or changed ({p.stat().st_size} bytes, {rec.get('bytes')} recorded)"
    if _file_sha256(p) != rec.get("sha256"):
        return "corrupt (its sha256 differs from the manifest's)"
    try:
        rows = pq.read_metadata(p).num_rows
    except Exception as e:  # noqa: BLE001 - any unreadable footer is a damaged part
        return f"unreadable Parquet footer ({e})"
    if rows != rec.get("rows"):
        return f"{rows} rows, {rec.get('rows')} recorded"
    return None


def is_dataset(d: str | Path) -> bool:
    """Does directory `d` hold a flexwalk dataset (a manifest or part files)?"""
    d = Path(d)
    return d.is_dir() and ((d / MANIFEST).is_file() or any(d.glob("part-*.parquet")))


def dataset_holding(d: str | Path) -> Path | None:
    """The flexwalk dataset at `d` or at a folder above it, or None: a report written there
    would be read as part of that dataset (pyarrow reads subfolders too)."""
    p = Path(d).resolve()
    for q in (p, *p.parents):
        if is_dataset(q):
            return q
    return None


def verify_parts(results: str | Path, man: dict) -> None:
    """Check every done part against the manifest's size and sha256 before it is read, so
    that a damaged part is named, not read as changed numbers. Raises StoreError."""
    r = Path(results)
    recs = man.get("parts", {})
    if not recs:
        return  # a manifest from before the checksums: nothing to check against
    for c in man["done"]:
        problem = _part_problem(r, c, recs.get(str(c)))
        if problem is not None:
            raise StoreError(
                f"{r / part_name(c)}: {problem}; run the sweep again with the same --out "
                "to recompute it"
            )


def is_inside(a: str | Path, b: str | Path) -> bool:
    """Is `a` equal to or inside directory `b`?"""
    pa, pb = Path(a).resolve(), Path(b).resolve()
    return pa == pb or pb in pa.parents


def require_dataset(
    results: str | Path,
    *,
    allow_partial: bool = False,
    partial_flag: str | None = "--allow-partial",
) -> dict:
    """Check that `results` is a dataset to read: its completeness as a dict (complete is
    None when there is no manifest to say). Raises StoreError with what is wrong."""
    r = Path(results)
    if not r.is_dir():
        raise StoreError(f"{r}: not a directory")
    parts = sorted(r.glob("part-*.parquet"))
    man = read_manifest(r)
    if man is None and not parts:
        raise StoreError(f"{r}: not a flexwalk dataset (no _manifest.json, no part files)")
    foreign = _foreign(r)
    if foreign:  # pd.read_parquet(r) would read them as data, or fail on them
        names = ", ".join(p.name for p in foreign[:3]) + (" ..." if len(foreign) > 3 else "")
        raise StoreError(
            f"{r}: holds {len(foreign)} file(s) flexwalk did not write ({names}); "
            "pd.read_parquet reads every file in a dataset's folder, so move them out"
        )
    if not parts:
        raise StoreError(f"{r}: no part files yet (the sweep has not finished a chunk)")
    if man is None:
        return {
            "complete": None,
            "n_chunks": len(parts),
            "chunks_done": len(parts),
            "n_walkers": None,
            "walkers_done": None,
        }
    verify_parts(r, man)
    for name in man.get("sidecars") or {}:
        problem = sidecar_problem(r, name)
        if problem:
            raise StoreError(
                f"{r / name}: {problem}; run the sweep again with the same --out to recompute it"
            )
    n_chunks = man.get("chunking", {}).get("n_chunks", man.get("n_chunks"))
    rows = man.get("parts", {})
    if rows:
        walkers_done = sum(v["rows"] for v in rows.values())
    else:  # a manifest from before the checksums: count the parts' rows
        walkers_done = sum(
            pq.read_metadata(r / part_name(c)).num_rows
            for c in man["done"]
            if (r / part_name(c)).is_file()
        )
    complete = len(man["done"]) >= n_chunks
    n_walkers = man.get("n_walkers") or (walkers_done if complete else None)
    st = {
        "complete": complete,
        "n_chunks": n_chunks,
        "chunks_done": len(man["done"]),
        "n_walkers": n_walkers,
        "walkers_done": walkers_done,
    }
    if man.get("adaptive"):
        st["complete"] = True  # an adaptive search ends when it converges
    if not st["complete"] and not allow_partial:
        also = f", or pass {partial_flag}" if partial_flag else ""
        raise StoreError(
            f"{r}: incomplete: {st['chunks_done']} of {n_chunks} chunks done; run "
            f"the sweep again to finish it{also}"
        )
    return st


def outcome_counts(out: str | Path) -> dict[str, int]:
    """Walkers per outcome over the dataset's parts."""
    col = pd.read_parquet(out, columns=["outcome"]).outcome.astype(str)
    return {k: int(v) for k, v in col.value_counts().items()}


def dataset_info(results: str | Path) -> dict:
    """What `flexwalk info` prints: completeness, config, models, axes, outcomes, provenance."""
    st = require_dataset(results, allow_partial=True)
    prov = provenance(results)
    return {
        "path": str(results),
        **st,
        "sweep_name": prov.get("sweep_name"),
        "config_path": prov.get("config_path"),
        "config_sha256": prov.get("config_sha256"),
        "models": sorted(prov.get("models", {})),
        "axes": prov.get("axes", []),
        "outcomes": outcome_counts(results),
        "flexwalk_version": prov.get("flexwalk_version"),
        "format_version": (read_manifest(Path(results)) or {}).get("format_version", 1),
        "git_commit": prov.get("git_commit"),
        "run_started_utc": prov.get("run_started_utc"),
        "dt_s": prov.get("dt_s"),
        "horizon_s": prov.get("horizon_s"),
        "early_exit": prov.get("early_exit", {}).get("on"),
        "backend": prov.get("backend"),
    }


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
