"""The described body: the planar five-link biped's generalized coordinates, its two legs
and its neurons, named once. `kernels.layout` builds the state row and its semantic views
(`hip_x`, `hip_height`, `hip_vx`, `thigh(leg)`, `shank(leg)`, `knee(leg)`,
`posture(leg)`) from it, so that code outside `kernels/` asks for a hip or a knee, never
for a raw coordinate (x1, x3 - x4, u13)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Coordinate:
    """One generalized coordinate: its row name, its role, unit and meaning."""

    name: str
    role: str
    unit: str
    doc: str


@dataclass(frozen=True)
class Leg:
    """One leg: its key ("a", "b": the discrete slots' suffix), its label, the coordinates
    of its thigh and shank (rad from the downward vertical, forward positive) and the
    posture controller's pair of neurons that gate its knee at BSP (Eq. 2, 1-based)."""

    key: str
    label: str
    thigh: str
    shank: str
    posture: tuple[int, int]


@dataclass(frozen=True)
class Body:
    """A body: its coordinates (in row order), the hip's two, its legs and its neurons."""

    coords: tuple[Coordinate, ...]
    hip_x: str
    hip_y: str
    legs: tuple[Leg, ...]
    neurons: int  # Bonhoeffer-van der Pol neurons (u, v each)
    cpg_neurons: int  # the first this many form the CPG

    @property
    def q_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.coords)

    def leg(self, key: str) -> Leg:
        for g in self.legs:
            if g.key == key:
                return g
        raise KeyError(f"no leg {key!r}; the legs are {[g.key for g in self.legs]}")

    @property
    def joint_coords(self) -> tuple[str, ...]:
        """The legs' angle coordinates, thigh then shank per leg (a reading's [start] keys
        beside the hip's)."""
        return tuple(c for g in self.legs for c in (g.thigh, g.shank))


BIPED = Body(
    coords=(
        Coordinate("x1", "hip_x", "m", "hip x"),
        Coordinate("x2", "hip_y", "m", "hip height"),
        Coordinate("x3", "thigh_a", "rad", "thigh A angle"),
        Coordinate("x4", "shank_a", "rad", "shank A angle"),
        Coordinate("x5", "thigh_b", "rad", "thigh B angle"),
        Coordinate("x6", "shank_b", "rad", "shank B angle"),
    ),
    hip_x="x1",
    hip_y="x2",
    legs=(Leg("a", "A", "x3", "x4", (13, 14)), Leg("b", "B", "x5", "x6", (15, 16))),
    neurons=16,
    cpg_neurons=12,
)
