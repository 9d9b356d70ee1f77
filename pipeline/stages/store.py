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

MANIFEST = "_manifest.json"


class StoreError(RuntimeError):
    """The output directory cannot take this sweep (e.g. it holds another config's results)."""


def part_name(chunk: int) -> str:
    return f"part-{chunk:05d}.parquet"


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = _tmp_name(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)  # a full disk or a file-size limit leaves nothing half-made
        raise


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
    """A traced table (one row per sample) beside the parts, atomically."""
    table = pa.Table.from_pandas(df, preserve_index=False)
    return _write_table(Path(out) / name, table, provenance)


def _read_hidden(out: str | Path, name: str) -> pd.DataFrame | None:
    p = Path(out) / name
    return pd.read_parquet(p) if p.is_file() else None


def has_fig3(out: str | Path) -> bool:
    return (Path(out) / FIG3).is_file()


def write_fig3(out: str | Path, df: pd.DataFrame, provenance: dict) -> Path:
    return _write_hidden(out, FIG3, df, provenance)


def read_fig3(out: str | Path) -> pd.DataFrame | None:
    return _read_hidden(out, FIG3)


def has_boundary(out: str | Path) -> bool:
    return (Path(out) / BOUNDARY).is_file()


def write_boundary(out: str | Path, df: pd.DataFrame, provenance: dict) -> Path:
    return _write_hidden(out, BOUNDARY, df, provenance)


def read_boundary(out: str | Path) -> pd.DataFrame | None:
    return _read_hidden(out, BOUNDARY)


class Interrupted:
    """What the last interrupted sweep had done, for the CLI's one-line message."""

    last: str | None = None


LOCK = "_lock.json"
OURS_FIXED = (MANIFEST, LOCK, FIG3, BOUNDARY)  # besides part-NNNNN.parquet, .*.tmp-* files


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


def _fsync_dir(d: Path) -> None:
    fd = os.open(d, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _lock_holder(out: Path) -> dict | None:
    """The live writer holding `out`'s lock, or None (no lock, or a stale one)."""
    p = out / LOCK
    try:
        info = json.loads(p.read_text())
    except FileNotFoundError:
        return None
    except ValueError:
        return None  # half-written by a writer killed at that moment: stale
    import socket

    if info.get("host") == socket.gethostname() and not _pid_alive(int(info.get("pid", -1))):
        return None
    return info


def _busy(out: Path, holder: dict) -> StoreError:
    import socket

    msg = (
        f"{out}: already being written by PID {holder.get('pid')} on "
        f"{holder.get('host')} since {holder.get('since')}"
    )
    if holder.get("host") != socket.gethostname():  # this host cannot see whether it lives
        msg += (
            f"; if that process is gone (a batch system's kill, a lost node), delete "
            f"{out / LOCK} and run the same command again to resume"
        )
    return StoreError(msg)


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


class DirLock:
    """An exclusive writer's lock on a dataset directory (a `_lock.json` made with O_EXCL).
    A lock whose process is gone (same host) is stale and is taken over."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.created_dir = False

    def __enter__(self) -> DirLock:
        import socket
        import time

        if not self.out.exists():
            self.out.mkdir(parents=True)
            self.created_dir = True
        info = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        p = self.out / LOCK
        for _ in range(2):
            try:
                fd = os.open(p, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = _lock_holder(self.out)
                if holder is not None:
                    raise _busy(self.out, holder) from None
                p.unlink(missing_ok=True)  # stale: its writer is gone
                continue
            with os.fdopen(fd, "w") as f:
                json.dump(info, f)
            return self
        raise StoreError(f"{self.out}: could not take the lock")

    def __exit__(self, *exc) -> None:
        (self.out / LOCK).unlink(missing_ok=True)
        if self.created_dir and self.out.is_dir() and not any(self.out.iterdir()):
            self.out.rmdir()  # nothing was written: leave nothing behind


def _file_sha256(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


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
    import sys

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
