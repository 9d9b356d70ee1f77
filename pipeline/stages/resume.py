"""Resuming a sweep: the manifest's key against this run's (what differs, and how to proceed),
the chunks already done and intact, and each chunk marked done as it lands."""

from __future__ import annotations

import sys
from pathlib import Path

import pyarrow.parquet as pq

from pipeline.stages.config import meaning_differences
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
    "config_sha256": "the config's meaning",
    "chunking": "the chunking (--chunk-size or settings.chunk_size)",
    "models_sha256": "the model reading(s)",
    "code_sha256": "the kernel or pipeline code that computes the numbers",
}


def _differences(man: dict, key: dict) -> list[str]:
    if "code_sha256" not in man or man.get("format_version", 1) != FORMAT_VERSION:
        return [f"the dataset's format (format_version {man.get('format_version', 1)}, written "
                f"by an older flexwalk; this one writes {FORMAT_VERSION})"]  # fmt: skip
    out = []
    for k in KEY_WHAT:
        if man.get(k) == key.get(k):
            continue
        fields = meaning_differences(man.get("config") or {}, key.get("config") or {})
        if k == "config_sha256" and man.get("config") and fields:
            out.append("the config's " + ", ".join(fields))
        else:
            out.append(KEY_WHAT[k])
    return out


def refuse_another_sweep(out: Path, key: dict, n_chunks: int, overwrite: bool) -> None:
    """Refuse, before any work (the warm-ups), to resume into `out` a sweep that differs
    from the one that wrote it; read-only. Raises StoreError naming what changed."""
    man = read_manifest(Path(out))
    if man is None or overwrite:
        return
    key = {**key, "chunking": {**key.get("chunking", {}), "n_chunks": n_chunks}}
    diff = _differences(man, key)
    if diff:
        raise StoreError(
            f"{out}: holds results of another sweep: {'; '.join(diff)} changed. To keep "
            "them, give another --out (make sweep: make sweep OUT=DIR); to replace them, "
            "add --overwrite (make sweep: remove the directory first)"
        )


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
    refuse_another_sweep(out, key, n_chunks, overwrite)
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
