"""The CPG-reset strategy: at each leg A touchdown from onset on, the CPG moves toward its
condition's limit cycle's state at touchdown (`equations.cpg_reset`)."""

from __future__ import annotations

from kernels.blocks import Block, Input
from kernels.blocks.cpg import CPG_COORDS

RESET = Block(
    "reset",
    "the CPG reset: how far, and to which state (the section input reset_*)",
    inputs=(Input("cpg_reset", 0.0, "1, the fraction of the way to reset_* at each touchdown"),),
    section=tuple(Input(f"reset_{n}", 0.0, "the CPG reset's target") for n in CPG_COORDS),
)
