"""The kernel's concerns, each a small declared block: what it adds to a walker's rows.

A block names its per-walker experiment inputs (with their 'no push' defaults and units),
its section inputs (the same for every walker of one limit cycle), its discrete slots (per
leg and global) and the discrete slots early exit compares. `kernels.layout` concatenates
the blocks of `BLOCKS`, in that order, into the rows the kernel keeps; nothing else lists
a row's names. A new concern is a new module here and one entry in `BLOCKS`.
"""

from __future__ import annotations

from dataclasses import dataclass

# Named sentinels of the experiment inputs: times and places that no run reaches
NEVER_S = 1e9  # s: an onset (or an early-exit start) that never comes
REST_OF_RUN_S = 1e9  # s: a duration or a window that outlasts any horizon
FAR_M = 1e9  # m: a terrain feature (ramp, step) that no walker reaches


@dataclass(frozen=True)
class Input:
    """One experiment input: its name, its default ('no push': what an unnamed input
    means), and its unit and meaning."""

    name: str
    default: float
    doc: str


@dataclass(frozen=True)
class Block:
    """One concern's share of the kernel's rows."""

    name: str
    doc: str
    inputs: tuple[Input, ...] = ()  # per walker
    section: tuple[Input, ...] = ()  # per limit cycle (a table row shared by its walkers)
    leg_slots: tuple[tuple[str, str], ...] = ()  # (name, meaning): one slot per leg
    slots: tuple[tuple[str, str], ...] = ()  # (name, meaning): global slots
    settle: tuple[str, ...] = ()  # its discrete slots that early exit compares

    def __post_init__(self) -> None:
        names = [i.name for i in self.inputs + self.section]
        names += [n for n, _ in self.leg_slots + self.slots]
        dup = {n for n in names if names.count(n) > 1}
        assert not dup, f"block {self.name}: {sorted(dup)} declared twice"
        assert set(self.settle) <= {n for n, _ in self.slots}, f"block {self.name}: settle"


def concat(blocks: tuple[Block, ...], field: str) -> tuple:
    """`field` of every block in order (e.g. all per-walker inputs); a name in two blocks
    is an error."""
    out = tuple(x for b in blocks for x in getattr(b, field))
    names = [x if isinstance(x, str) else x[0] if isinstance(x, tuple) else x.name for x in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    assert not dup, f"{field}: {dup} declared by two blocks"
    return out
