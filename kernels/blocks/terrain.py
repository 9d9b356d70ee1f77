"""The ground's shape: a ramp, a step and rough ground (`body.smooth_terrain`,
`body.rough_level`)."""

from __future__ import annotations

from kernels.blocks import FAR_M, Block, Input

TERRAIN = Block(
    "terrain",
    "the ground under each ankle: level, a ramp, a step, rough ground's random levels",
    inputs=(
        Input("slope_x", FAR_M, "m, the ramp starts here (ground x)"),
        Input("slope_sin", 0.0, "1, sin of the ramp's angle (uphill positive)"),
        Input("slope_cos", 1.0, "1, its cos"),
        Input("step_x", FAR_M, "m, a step of the ground here"),
        Input("step_h", 0.0, "m, its height (up positive)"),
        Input("rough_x", FAR_M, "m, rough ground from here on (ground x)"),
        Input("rough_sigma", 0.0, "m, the standard deviation of its levels (0: level)"),
        Input("rough_step", 0.3, "m, a new level every this far"),
        Input("rough_seed", 0.0, "an integer: which random ground"),
    ),
    leg_slots=(("rough", "m, rough ground's level under the ankle at the step's start"),),
)
