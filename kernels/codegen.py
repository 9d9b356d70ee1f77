"""Trace `equations.full_step` into straight-line Python source, and count its work.

The backend-neutral equations run on any number-like type. Running them on `Sym` records
every operation as one SSA assignment; the result is the plain source of one full step
(events + RK4 + fall check) for one walker, which a third backend (the numba port in
``kernels/peers``) compiles, and whose operation counts give the roofline's flops per step.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from . import equations as eq
from .params import N_STATE, PARAM_NAMES, Reading


class Tape:
    def __init__(self, poly_trig: bool = False):
        self.poly_trig = poly_trig  # sin/cos as `equations.sincos_poly` instead of libm
        self.lines: list[str] = []
        self.ops: Counter = Counter()
        self.n = 0

    def emit(self, expr: str, kind: str) -> Sym:
        name = f"t{self.n}"
        self.n += 1
        self.lines.append(f"    {name} = {expr}")
        self.ops[kind] += 1
        return Sym(self, name)


def _s(x) -> str:
    return x.name if isinstance(x, Sym) else repr(float(x))


class Sym:
    """A traced scalar."""

    __slots__ = ("tape", "name")

    def __init__(self, tape: Tape, name: str):
        self.tape, self.name = tape, name

    def _bin(self, o, op, kind, rev=False):
        a, b = (_s(o), self.name) if rev else (self.name, _s(o))
        return self.tape.emit(f"{a} {op} {b}", kind)

    def __add__(self, o):
        return self._bin(o, "+", "add")

    def __radd__(self, o):
        return self._bin(o, "+", "add", True)

    def __sub__(self, o):
        return self._bin(o, "-", "add")

    def __rsub__(self, o):
        return self._bin(o, "-", "add", True)

    def __mul__(self, o):
        return self._bin(o, "*", "mul")

    def __rmul__(self, o):
        return self._bin(o, "*", "mul", True)

    def __truediv__(self, o):
        return self._bin(o, "/", "div")

    def __rtruediv__(self, o):
        return self._bin(o, "/", "div", True)

    def __neg__(self):
        return self.tape.emit(f"-{self.name}", "neg")

    def __abs__(self):
        return self.tape.emit(f"abs({self.name})", "abs")

    def __gt__(self, o):
        return self.tape.emit(f"1.0 if {self.name} > {_s(o)} else 0.0", "cmp")

    def __lt__(self, o):
        return self.tape.emit(f"1.0 if {self.name} < {_s(o)} else 0.0", "cmp")

    def __ge__(self, o):
        return self.tape.emit(f"1.0 if {self.name} >= {_s(o)} else 0.0", "cmp")

    def __eq__(self, o):
        return self.tape.emit(f"1.0 if {self.name} == {_s(o)} else 0.0", "cmp")

    def __or__(self, o):
        return self.tape.emit(f"1.0 if {self.name} + {_s(o)} > 0.5 else 0.0", "cmp")

    __hash__ = None  # type: ignore[assignment]

    @property
    def _fw_poly(self) -> bool:
        return self.tape.poly_trig

    def _fw_rint(self):
        return self.tape.emit(f"np.rint({self.name})", "round")

    def _fw_floor(self):
        return self.tape.emit(f"math.floor({self.name})", "round")

    def _fw_max0(self):
        return self.tape.emit(f"max({self.name}, 0.0)", "cmp")

    def _fw_sel(self, c, a, b):
        return self.tape.emit(f"{_s(a)} if {_s(c)} > 0.5 else {_s(b)}", "cmp")

    def _fw_sin(self):
        return self.tape.emit(f"math.sin({self.name})", "sin")

    def _fw_cos(self):
        return self.tape.emit(f"math.cos({self.name})", "cos")


@dataclass(frozen=True)
class Traced:
    source: str  # defines step(x, p, e, dt, h_fall, out)
    ops: dict[str, int]  # operation counts of one full step

    @property
    def flops(self) -> int:
        """+, -, *, / and negation; sin/cos counted separately."""
        return sum(self.ops.get(k, 0) for k in ("add", "mul", "div", "neg"))


def trace_step(reading: Reading, poly_trig: bool = False) -> Traced:
    """Source of one full step of `reading` for one walker, and its operation counts.

    `poly_trig`: the kernel sines and cosines as the Taichi kernel computes them
    (`equations.sincos_poly`), not as libm calls.
    """
    tape = Tape(poly_trig)
    nx = N_STATE + eq.N_DISC
    x = [Sym(tape, f"x[{k}]") for k in range(nx)]
    p = eq.ParamView([Sym(tape, f"p[{k}]") for k in range(len(PARAM_NAMES))])
    e = [Sym(tape, f"e[{k}]") for k in range(len(eq.EXP_NAMES))]
    dt, h_fall = Sym(tape, "dt"), Sym(tape, "h_fall")
    c = eq.Ctx(p, e, reading.variant, reading.weights)
    s, d = eq.full_step(x[:N_STATE], x[N_STATE:], dt, c, h_fall)
    out = list(s) + list(d)
    body = [
        "import math",
        "",
        "import numpy as np",
        "",
        "",
        "def step(x, p, e, dt, h_fall, out):",
        *tape.lines,
    ]
    body += [f"    out[{k}] = {_s(v)}" for k, v in enumerate(out)]
    return Traced(source="\n".join(body) + "\n", ops=dict(tape.ops))
