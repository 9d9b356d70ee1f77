"""Files a dataset is made of, written safely: atomic writes (a temporary file, fsync, rename),
file checksums, and the writer's lock on a directory (`DirLock`, stale when its process is
gone)."""

from __future__ import annotations

import hashlib
import json
import os
import socket
import time
from pathlib import Path


class StoreError(RuntimeError):
    """The output directory cannot take this sweep (e.g. it holds another config's results)."""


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


LOCK = "_lock.json"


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


FRESH_S = 1.0  # s: an unreadable lock younger than this is one being written, not stale
TAKEOVER = ".takeover"  # suffix of the lock's take-over mutex (`DirLock`)


def _lock_holder(out: Path) -> dict | None:
    """The live writer holding `out`'s lock, or None (no lock, or a stale one)."""
    p = out / LOCK
    try:
        info = json.loads(p.read_text())
    except FileNotFoundError:
        return None
    except ValueError:  # empty or half-written: a writer between O_EXCL and its write ...
        try:
            young = time.time() - p.stat().st_mtime < FRESH_S
        except FileNotFoundError:
            return None
        if young:  # ... is writing it now: held
            return {"pid": "?", "host": "?", "since": "just now (the lock is being written)"}
        return None  # ... or was killed at that moment: stale

    if info.get("host") == socket.gethostname() and not _pid_alive(int(info.get("pid", -1))):
        return None
    return info


def _busy(out: Path, holder: dict) -> StoreError:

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


def _take_over(out: Path) -> bool:
    """Remove a stale lock of `out`, if this process wins the take-over: only the holder of
    the O_EXCL mutex `_lock.json.takeover` may unlink the lock, after checking again that it
    is stale, so two writers that both found it stale never unlink each other's new lock.
    False: another writer holds the mutex (one left by a killed writer expires in 5 s)."""
    t = out / (LOCK + TAKEOVER)
    try:
        fd = os.open(t, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        try:
            if time.time() - t.stat().st_mtime > 5.0:
                t.unlink(missing_ok=True)
        except FileNotFoundError:
            pass
        return False
    os.close(fd)
    try:
        if _lock_holder(out) is None:
            (out / LOCK).unlink(missing_ok=True)  # stale: its writer is gone
        return True
    finally:
        t.unlink(missing_ok=True)


class DirLock:
    """An exclusive writer's lock on a dataset directory (a `_lock.json` made with O_EXCL).
    A lock whose process is gone (same host) is stale and is taken over."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.created_dir = False

    def __enter__(self) -> DirLock:

        if not self.out.exists():
            self.out.mkdir(parents=True)
            self.created_dir = True
        info = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        p = self.out / LOCK
        for _ in range(3):
            try:
                fd = os.open(p, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = _lock_holder(self.out)
                if holder is not None:
                    raise _busy(self.out, holder) from None
                if not _take_over(self.out):  # another writer is taking the stale lock over
                    time.sleep(0.05)
                continue
            with os.fdopen(fd, "w") as f:
                json.dump(info, f)
            return self
        holder = _lock_holder(self.out)
        if holder is not None:
            raise _busy(self.out, holder)
        raise StoreError(f"{self.out}: could not take the lock")

    def __exit__(self, *exc) -> None:
        (self.out / LOCK).unlink(missing_ok=True)
        if self.created_dir and self.out.is_dir() and not any(self.out.iterdir()):
            self.out.rmdir()  # nothing was written: leave nothing behind


def _file_sha256(path: Path) -> str:

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
