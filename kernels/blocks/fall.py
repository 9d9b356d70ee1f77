"""The fall check: the one threshold the kernel applies (`events.fall_check`)."""

from __future__ import annotations

from kernels.blocks import Block

FALL = Block(
    "fall check",
    "the hip's lowest height, and whether and when the walker fell or diverged",
    slots=(
        ("hip_min", "m, the lowest hip height"),
        ("fallen", "1 once fallen"),
        ("diverged", "1 once the state is not finite"),
        ("t_fall", "s, NaN-free: -1 when no fall"),
    ),
)
