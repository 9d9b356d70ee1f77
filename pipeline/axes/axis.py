"""What one experiment axis says: its name, unit, bounds, default, kernel input, column,
label, and the rules the scenario and the analysis read from it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from kernels.validate import bounds_text, within

INF = math.inf
PARAM_PREFIX = "params."
WEIGHT_PREFIX = "weights."  # weights.<i>-><j>: the weight of the connection from i to j


def _is_nan(x: Any) -> bool:
    return isinstance(x, float) and math.isnan(x)


@dataclass(frozen=True)
class Axis:
    """One experiment axis: what a walker may differ in."""

    name: str  # key in [axes] and [[walkers]]
    unit: str
    label: str  # report label, with unit
    default: Any  # value when the axis is not swept (None: the model reading's own)
    column: str = ""  # dataset column ("": the name)
    kind: str = "float"  # "float" | "angle" (rad; '0.05pi' strings, *_over_pi alias) | "model"
    # | "choice" (one of `choices`, a string column)
    exp: str | None = None  # kernel experiment input it feeds (kernels.layout.EXP_NAMES)
    param: str | None = None  # or the model parameter it overrides (kernels.params.Params)
    weight: tuple[int, int] | None = None  # or the connection (from, to) whose weight it sets
    lo: float = -INF
    hi: float = INF
    lo_open: bool = False
    hi_open: bool = False
    doc: str = ""
    choices: tuple[str, ...] = ()  # kind "choice": the allowed values
    # an unset value (NaN) takes this other axis's value (`scenario.resolve_follows`)
    follows: str | None = None
    # a perturbation kind this axis sizes (the analysis's `perturbation` column), its size
    # |value - default| in the axis's unit, and the names of its + and - sides (() : none)
    perturbation: str | None = None
    directions: tuple[str, ...] = ()
    # the axis that holds how long the perturbation lasts after onset (None: to the end of
    # the run); a perturbation that outlasts the horizon never lets the walker settle
    lasts: str | None = None
    waits: bool = False  # a window after onset that early exit always waits out
    # a perturbation the walker leaves behind (a patch of ground): never its condition
    passes: bool = False
    # under this perturbation the walker has no limit cycle to settle on (random ground)
    periodic: bool = True
    # settle coordinates (`kernels.layout.SETTLE_COORDS`) that are not periodic under this
    # perturbation (a ramp: the hip climbs), left out of its cycle's early-exit distance
    drifts: tuple[str, ...] = ()
    controller: bool = False  # an input of the phi_c controller (calibrate may search it)
    integer: bool = False  # whole numbers only; {count = n} is 0 .. n - 1
    # a sampling unit (the onset phase, the terrain seed): an outcome is a probability over
    # its values, never a condition of its own
    sampling_unit: bool = False
    strategy: str = ""  # the strategy this axis switches on ("reset": phase resetting)

    def __post_init__(self) -> None:
        if not self.column:
            object.__setattr__(self, "column", self.name)

    @property
    def dtype(self) -> str:
        """Its column's Arrow type by name (`columns.arrow_type`)."""
        return "string" if self.kind in ("model", "choice") else "float64"

    @property
    def is_text(self) -> bool:
        """A string column (a model name or a choice), not a number."""
        return self.kind in ("model", "choice")

    def check(self, x: float) -> str | None:
        """None if `x` is a valid value, else the problem."""
        if self.kind == "choice":
            return None if x in self.choices else f"must be one of {list(self.choices)}, got {x!r}"
        if _is_nan(x) and _is_nan(self.default):  # an axis whose default NaN means 'unset'
            return None
        if not within(x, self.lo, self.hi, self.lo_open, self.hi_open):
            return f"must be {bounds_text(self.lo, self.hi, self.lo_open, self.hi_open)}, got {x:g}"
        if self.integer and x != math.floor(x):
            return f"must be a whole number, got {x:g}"
        return None

    @property
    def over_pi_column(self) -> str | None:
        """Angles also get a column in multiples of pi."""
        return f"{self.name}_over_pi" if self.kind == "angle" else None

    @property
    def columns(self) -> tuple[str, ...]:
        return (self.column,) + ((self.over_pi_column,) if self.over_pi_column else ())
