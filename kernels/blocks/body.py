"""The body's own perturbation (an ankle impairment) and its contact with the ground: the
anchors, touchdowns and lift-offs, the friction cone and the friction measures."""

from __future__ import annotations

import math

from kernels.blocks import FAR_M, REST_OF_RUN_S, Block, Input

BODY = Block(
    "body",
    "the ankle torque levels of each leg in [onset, onset + ankle_duration)",
    inputs=(
        Input("ankle_a", 1.0, "1, ankle torque level of leg A (x alpha_l) from onset"),
        Input("ankle_b", 1.0, "1, of leg B (x alpha_r)"),
        Input("ankle_duration", REST_OF_RUN_S, "s, how long the ankle change lasts"),
    ),
)
CONTACT = Block(
    "contact",
    "the ground contact: anchors, debounced touchdowns, the friction cone and its measures",
    inputs=(
        Input("friction_check", 0.0, "1: measure the friction ratio (`Variant.friction`)"),
        Input("patch_mu", math.inf, "1, friction coefficient of the slippery patch"),
        Input("patch_x", FAR_M, "m, the patch starts here (ground x)"),
        Input("patch_end", FAR_M, "m, and ends here"),
    ),
    leg_slots=(
        ("contact", "1 while the ankle is below the ground"),
        ("ax", "m, the contact spring's anchor x"),
        ("ay", "m, its y"),
        ("t_td", "s, the last touchdown"),
        ("t_lo", "s, the last lift-off"),
        ("slipped", "1 once the anchor has slid in this stance (`events.ground_grip`)"),
    ),
    slots=(
        ("friction_peak", "1, the largest |F_t| / F_n since onset (`events.friction_peak`)"),
        ("slip_m", "m, distance the anchors slid since onset (`events.ground_grip`)"),
        ("slip_steps", "stances with any slip since onset"),
        ("rcof_peak", "1, largest |F_t| / F_n on a foot with >= RCOF_LOAD of body weight"),
        ("rcof_n", "steps with a foot so loaded (each foot counts)"),
        ("rcof_above", "of those, steps whose ratio exceeds RCOF_LIMIT"),
    ),
)
