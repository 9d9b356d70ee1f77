"""The external forces on the hip: the push, a sustained wind, gusts (`control.push_force`)."""

from __future__ import annotations

from kernels.blocks import NEVER_S, Block, Input

FORCES = Block(
    "forces",
    "the horizontal hip force: the push, the sustained force and the gusts",
    inputs=(
        Input("force", 0.0, "N, horizontal push on the hip, forward positive"),
        Input("onset", NEVER_S, "s, push onset (also the start of every perturbation)"),
        Input("duration", 0.0, "s, push duration"),
        Input("sustained", 0.0, "N, constant horizontal hip force from onset on"),
        Input("gust", 0.0, "N, periodic gusts from onset on, in each period's first half"),
        Input("gust_period", 1.0, "s, the gusts' period"),
    ),
)
