"""A report owns its folder: it is written whole into a fresh folder beside the target,
under a lock, and renamed into place, with a `_report.json` that names the dataset it was
drawn from. So two reports into one --out never mix, an older report leaves no stale figure
behind, and a report of another dataset is replaced only on --overwrite."""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pipeline import __version__
from pipeline.stages.files import DirLock, StoreError

REPORT_MANIFEST = "_report.json"
# what a report writes: a folder of only these (an older report, from before the manifest)
# may be replaced; anything else in it is the user's and is never deleted
REPORT_SUFFIXES = (".html", ".png", ".svg", ".csv", ".gif", ".pdf", ".json")


def drawn_from(out: Path) -> str | None:
    """The dataset (absolute path) the report in `out` was drawn from, or None."""
    try:
        return str(json.loads((out / REPORT_MANIFEST).read_text())["dataset"])
    except (FileNotFoundError, ValueError, KeyError, TypeError):
        return None


def check_target(out: Path, results: Path, overwrite: bool) -> None:
    """Refuse, before any work, a target folder that is not this dataset's report to
    replace: another dataset's report (unless `overwrite`), or a folder of files a report
    does not write. Raises StoreError."""
    if not out.exists():
        return
    if not out.is_dir():
        raise StoreError(f"{out}: is a file, not a report folder")
    src = drawn_from(out)
    mine = str(results.resolve())
    if src is not None and src != mine and not overwrite:
        raise StoreError(
            f"{out}: holds the report of another dataset ({src}); give another --out, or "
            "--overwrite to replace it"
        )
    if src is None:
        other = [p.name for p in out.iterdir() if p.is_dir() or p.suffix not in REPORT_SUFFIXES]
        if other:
            raise StoreError(
                f"{out}: holds files a report does not write ({other[0]}"
                f"{f' and {len(other) - 1} more' if len(other) > 1 else ''}); give an empty "
                "or new --out"
            )


@contextmanager
def writing(out: Path, results: Path, overwrite: bool) -> Iterator[Path]:
    """Yield a fresh folder to write the report into; on success it replaces `out` whole
    (the older report's files go with it) and gets its `_report.json`. Under a lock beside
    `out`, so a second report into the same folder at once is refused."""
    out = Path(out).absolute()
    out.parent.mkdir(parents=True, exist_ok=True)
    with DirLock(out.parent / f".{out.name}.report-lock"):
        check_target(out, Path(results), overwrite)
        tmp = out.parent / f".{out.name}.tmp-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        try:
            yield tmp
            (tmp / REPORT_MANIFEST).write_text(
                json.dumps(
                    {
                        "dataset": str(Path(results).resolve()),
                        "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                        "flexwalk_version": __version__,
                        "files": sorted(p.name for p in tmp.iterdir()),
                    },
                    indent=1,
                )
            )
            old = out.parent / f".{out.name}.old-{os.getpid()}"
            if out.exists():
                out.rename(old)
            tmp.rename(out)
            shutil.rmtree(old, ignore_errors=True)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
