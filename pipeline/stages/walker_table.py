"""The walker table: one column per axis, stored as a grid's axes or as columns, whose
rows are taken lazily (a grid of 10^8 walkers is never built whole)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from pipeline.axes import AXIS, get_axis, is_dynamic
from pipeline.scenario import resolve_follows


def _follows(name: str) -> str | None:
    """The axis an unset value of axis `name` takes (`Axis.follows`), if any."""
    return None if is_dynamic(name) else AXIS[name].follows


class WalkerTable(Mapping):
    """The sweep's walkers: one column per axis. A grid is kept as its axes' values and
    expanded only for the rows asked for (`take`), so a 1e6-walker grid costs a chunk's
    memory, not the table's; list and random samples are stored as columns. Row order is
    C order over the axes (the last axis fastest), as `itertools.product` gives it."""

    def __init__(
        self, columns: dict[str, np.ndarray] | None = None, grid: dict[str, list] | None = None
    ):
        self._parts: list[WalkerTable] | None = None
        self._offsets = np.zeros(1, dtype=np.int64)  # first walker id of each part
        self._cols = columns
        self._grid = None if grid is None else {k: _column(k, v) for k, v in grid.items()}
        self._shape: tuple[int, ...] = () if self._grid is None else self._grid_shape(self._grid)

    @staticmethod
    def _grid_shape(grid: dict[str, np.ndarray]) -> tuple[int, ...]:
        return tuple(len(v) for v in grid.values())

    def _columns(self) -> dict[str, np.ndarray]:
        assert self._cols is not None, "a grid or a union has no stored columns"
        return self._cols

    @classmethod
    def union(cls, parts: list[WalkerTable]) -> WalkerTable:
        """The walkers of `parts` one after the other (a `[[grids]]` config), each kept lazy;
        every part has the same columns."""
        t = cls(columns={})
        t._cols = None
        t._parts = list(parts)
        names = list(parts[0])
        for p in parts[1:]:
            if list(p) != names:
                raise ValueError("the grids of a union must have the same axes")
        t._offsets = np.cumsum([0] + [p.n for p in parts])
        return t

    @property
    def n(self) -> int:
        if self._parts is not None:
            return int(self._offsets[-1])
        return (
            math.prod(self._shape)
            if self._grid is not None
            else len(next(iter(self._columns().values())))
        )

    def __getitem__(self, name: str) -> np.ndarray:
        if self._grid is None and self._parts is None:
            return self._columns()[name]
        return self.take(np.arange(self.n), (name,))[name]

    def _names(self):
        if self._parts is not None:
            return self._parts[0]._names()
        return self._grid if self._grid is not None else self._columns()

    def __iter__(self):
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    def take(self, ids: np.ndarray, names: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """The rows `ids` (walker ids), as one array per axis, with the follow rule applied
        (`scenario.resolve_follows`: an unset slow-side gain is the walker's own gain)."""
        names = tuple(names or tuple(self))
        extra = tuple(f for n in names if (f := _follows(n)) and f not in names)
        out = resolve_follows(self._take(ids, names + extra))
        for k in extra:
            del out[k]
        return out

    def _take(self, ids: np.ndarray, names: tuple[str, ...]) -> dict[str, np.ndarray]:
        ids = np.asarray(ids, dtype=np.int64)
        if self._parts is not None:
            part = np.searchsorted(self._offsets, ids, side="right") - 1
            out = {
                k: np.empty(len(ids), dtype=object if get_axis(k).is_text else float) for k in names
            }
            for j in np.unique(part):
                sel = part == j
                got = self._parts[j]._take(ids[sel] - self._offsets[j], names)
                for k in names:
                    out[k][sel] = got[k]
            return out
        if self._grid is None:
            cols = self._columns()
            return {k: cols[k][ids] for k in names}
        idx = np.unravel_index(ids, self._shape)
        pos = {k: i for i, k in enumerate(self._grid)}
        return {k: self._grid[k][idx[pos[k]]] for k in names}

    def unique(self, name: str) -> list:
        """The distinct values of column `name`, sorted (without expanding a grid)."""
        if self._parts is not None:
            return sorted({v for p in self._parts for v in p.unique(name)})
        col = self._grid[name] if self._grid is not None else self._columns()[name]
        return sorted(set(col.tolist()))

    def with_constant(self, name: str, value: Any) -> WalkerTable:
        """The same walkers with column `name` set to `value` on every row."""
        if self._parts is not None:
            return WalkerTable.union([p.with_constant(name, value) for p in self._parts])
        if self._grid is None:
            cols = self._columns()
            col = np.full(self.n, value, dtype=cols[name].dtype)
            return WalkerTable(columns={**cols, name: col})
        return WalkerTable(
            grid={
                **{k: list(v) for k, v in self._grid.items()},
                name: [value] * len(self._grid[name]),
            }
        )


def _column(name: str, values) -> np.ndarray:
    return np.asarray(values, dtype=object if get_axis(name).is_text else np.float64)


MAX_WALKERS = 10**8  # walkers one sweep may hold; beyond it the table alone needs many GiB


def _memory_available() -> int | None:
    """Bytes of memory available now (Linux MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None
