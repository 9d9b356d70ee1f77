"""Resuming a sweep: the manifest's key against this run's (what differs, and how to proceed),
the chunks already done and intact, and each chunk marked done as it lands."""

from __future__ import annotations

import sys
from pathlib import Path

import pyarrow.parquet as pq

from pipeline.stages.files import (
    LOCK,
    StoreError,
    _file_sha256,
    _fsync_dir,
)
from pipeline.stages.store import (
    FORMAT_VERSION,
    _is_ours,
    _part_problem,
    _refuse_foreign,
    part_name,
    read_manifest,
    write_manifest,
)

KEY_WHAT = {  # manifest key -> what it means and how to proceed
    "config_sha256": "the config text",
    "chunking": "the chunking (--chunk-size or settings.chunk_size)",
    "models_sha256": "the model reading(s)",
    "code_sha256": "the kernel or pipeline code that computes the numbers",
}


def _differences(man: dict, key: dict) -> list[str]:
    if "code_sha256" not in man or man.get("format_version", 1) != FORMAT_VERSION:
        return [f"the dataset's format (format_version {man.get('format_version', 1)}, written "
                f"by an older flexwalk; this one writes {FORMAT_VERSION})"]  # fmt: skip
    return [KEY_WHAT[k] for k in KEY_WHAT if man.get(k) != key.get(k)]


def prepare(out: Path, key: dict, n_chunks: int, overwrite: bool, n_walkers: int = 0) -> set[int]:
    """Open `out` for this sweep (under `DirLock`); return the chunks already done and
    intact. A resume needs the same `key` (config, chunking, readings, code); `overwrite`
    replaces another key's results, deleting only files flexwalk wrote. Parts the manifest
    lists are checked (size, sha256, Parquet footer, row count); a damaged one is reported on
    stderr and recomputed."""

    out = Path(out)
    _refuse_foreign(out)
    man = read_manifest(out)
    key = {**key, "chunking": {**key.get("chunking", {}), "n_chunks": n_chunks}}
    if man is None and any(p.name != LOCK for p in out.iterdir()) and not overwrite:
        raise StoreError(
            f"{out}: holds part files but no manifest; use --overwrite to replace them"
        )
    if man is not None and not overwrite:
        diff = _differences(man, key)
        if diff:
            raise StoreError(
                f"{out}: holds results of another sweep: {'; '.join(diff)} changed. To keep "
                "them, give another --out (make sweep: make sweep OUT=DIR); to replace them, "
                "add --overwrite (make sweep: remove the directory first)"
            )
    if man is None or overwrite:
        for f in out.iterdir():
            if f.name != LOCK and _is_ours(f):
                f.unlink()
        man = {**key, "format_version": FORMAT_VERSION, "n_walkers": n_walkers, "done": [],
               "parts": {}}  # fmt: skip
        write_manifest(out, man)
    for f in out.glob(".*.tmp-*"):  # left by a writer killed mid-write
        f.unlink()
    done, bad = set(), []
    for c in man["done"]:
        problem = _part_problem(out, c, man.get("parts", {}).get(str(c)))
        if problem:
            bad.append(f"{part_name(c)}: {problem}")
        else:
            done.add(c)
    if bad:
        for b in bad:
            print(f"flexwalk: {out}/{b}; recomputing it", file=sys.stderr)
        man["done"] = sorted(done)
        man["parts"] = {k: v for k, v in man.get("parts", {}).items() if int(k) in done}
        write_manifest(out, man)
    return done


def mark_done(out: Path, chunk: int) -> None:
    """Record chunk `chunk` as done, with its part's size, sha256 and row count (the part
    file is already fsynced and renamed into place)."""
    out = Path(out)
    man = read_manifest(out)
    assert man is not None
    p = out / part_name(chunk)
    _fsync_dir(out)
    man.setdefault("parts", {})[str(chunk)] = {
        "bytes": p.stat().st_size,
        "sha256": _file_sha256(p),
        "rows": pq.read_metadata(p).num_rows,
    }
    man["done"] = sorted(set(man["done"]) | {chunk})
    write_manifest(out, man)
