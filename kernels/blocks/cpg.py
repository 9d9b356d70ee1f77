"""The neurons: the CPG (neurons 1-12) and the posture gate of Eq. 2 (neurons 13-16 and the
latches of the gate readings, `events._latch`)."""

from __future__ import annotations

from kernels.blocks import Block

CPG_NEURONS = 12  # neurons 1..12 form the CPG
CPG_COORDS = tuple(f"u{i}" for i in range(1, CPG_NEURONS + 1)) + tuple(
    f"v{i}" for i in range(1, CPG_NEURONS + 1)
)  # the CPG's state: potentials and accommodations

GATE = Block(
    "posture gate",
    "the latched gate readings' latch per leg (`Variant.gate`)",
    leg_slots=(
        ("latch", "1 while the leg's gate latch is set"),
        ("t_set", "s, when it was set"),
        ("prev", "the latch's trigger signal at the last step"),
    ),
)
