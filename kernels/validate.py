"""One validation layer for every input file: sweep configs, model readings, calibrations.

Every problem is raised as an `InputError` whose message reads ``file: field: problem``,
which the CLI prints and turns into exit code 2. The helpers below are the only place that
decides what a number, a bounded number, a table or a set of known keys is.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any, TypeVar


class InputError(ValueError):
    """A bad input file or value; the message reads ``file: field: problem``."""


E = TypeVar("E", bound="InputError")


def err(src: str, where: str, msg: str, cls: type[E] = InputError) -> E:  # type: ignore[assignment]
    """An error naming the file `src` and the field `where` (empty: the file itself)."""
    return cls(f"{src}: {where}: {msg}" if where else f"{src}: {msg}")


def load_toml(path: str | Path, cls: type[InputError] = InputError) -> tuple[str, dict]:
    """(text, parsed data) of a TOML file, or an error naming the file."""
    p = Path(path)
    if not p.is_file():
        raise cls(f"{path}: file not found")
    text = p.read_text()
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise cls(f"{path}: invalid TOML: {e}") from None


def number(
    src: str,
    where: str,
    v: Any,
    *,
    integer: bool = False,
    cls: type[InputError] = InputError,
) -> float:
    """A finite number (an int when `integer`); booleans and strings are refused."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise err(src, where, f"must be a number, got {v!r}", cls)
    if not math.isfinite(v):
        raise err(src, where, f"must be finite, got {v!r}", cls)
    if integer and not isinstance(v, int):
        raise err(src, where, f"must be an integer, got {v!r}", cls)
    return float(v)


def bounds_text(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    """Human text of an interval: '> 0', '>= 0', 'in [0, 1)', ''."""
    if math.isinf(lo) and math.isinf(hi):
        return ""
    if math.isinf(hi):
        return f"{'>' if lo_open else '>='} {lo:g}"
    if math.isinf(lo):
        return f"{'<' if hi_open else '<='} {hi:g}"
    return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def within(x: float, lo: float, hi: float, lo_open: bool, hi_open: bool) -> bool:
    ok_lo = x > lo if lo_open else x >= lo
    ok_hi = x < hi if hi_open else x <= hi
    return ok_lo and ok_hi


def bounded(
    src: str,
    where: str,
    x: float,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = False,
    hi_open: bool = False,
    cls: type[InputError] = InputError,
) -> float:
    """`x` if it lies in the interval, else an error that states the interval."""
    if not within(x, lo, hi, lo_open, hi_open):
        raise err(src, where, f"must be {bounds_text(lo, hi, lo_open, hi_open)}, got {x:g}", cls)
    return x


def table(src: str, data: dict, key: str, cls: type[InputError] = InputError) -> dict:
    """The sub-table `key` of `data` (empty when absent)."""
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise err(src, key, "must be a table", cls)
    return t


def known_keys(
    src: str, prefix: str, tbl: dict, allowed, cls: type[InputError] = InputError
) -> None:
    """Refuse keys of `tbl` not in `allowed`, naming the first unknown one."""
    for k in tbl:
        if k not in allowed:
            raise err(src, f"{prefix}.{k}" if prefix else k, "unknown key", cls)


def string(src: str, where: str, v: Any, cls: type[InputError] = InputError) -> str:
    if not isinstance(v, str):
        raise err(src, where, f"must be a string, got {v!r}", cls)
    return v
