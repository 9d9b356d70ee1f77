"""The gait statistics the classifier reads (`events._touchdown`, `events.perturbed_steps`,
`events.time_summaries`) and early exit's test of the limit cycle (`events.settle`)."""

from __future__ import annotations

from kernels.blocks import NEVER_S, Block, Input

GAIT = Block(
    "gait statistics",
    "touchdown counts and step sums over the steady part, the knee at BSP, the recovery "
    "stamps and the steps on a perturbation",
    inputs=(
        Input("t_stat", 0.0, "s, summaries of the steady part start here"),
        Input("step_ref", 0.0, "s, reference step period for the recovery test (0: none)"),
        Input("recover_tol", 0.05, "1, relative step-period tolerance of the recovery test"),
        Input("break_tol", 0.3, "1, a touchdown this far (relative) off step_ref is broken"),
    ),
    slots=(
        ("last_leg", "0 = A, 1 = B, -1 none"),
        ("t_last_td", "s"),
        ("n_td_a", "leg A touchdowns"),
        ("n_td_b", "leg B touchdowns"),
        ("n_alt", "alternating touchdowns after t_stat"),
        ("n_same", "same-leg repeats after t_stat"),
        ("step_sum", "s"),
        ("step_sumsq", "s^2"),
        ("knee_n", "touchdowns with the knee read"),
        ("knee_sum", "rad"),
        ("knee_sumsq", "rad^2"),
        ("knee_last", "rad"),
        ("x_start", "m"),
        ("x_stat", "m, hip x at t_stat"),
        ("t_stat_reached", "s"),
        ("ds_time", "s, double support after t_stat"),
        ("air_time", "s, flight after t_stat"),
        ("stat_time", "s"),
        ("t_last_bad", "s, last touchdown off the reference rhythm"),
        ("t", "s, current time"),
        ("x_last_td", "m, hip x at the last touchdown (either leg)"),
        ("pert_steps", "steps on the perturbation (`events.perturbed_steps`)"),
        ("in_break", "1: the last of them was broken (a stumble goes on)"),
    ),
)
# Early exit compares these state coordinates with the limit cycle's on its section (leg A
# touchdown): the body but hip x (which is not periodic) and the neuron potentials, and the
# blocks' `settle` slots (a controller's own state): section inputs ref_* and inv_* each
SETTLE_STATE = (
    ("x2", "x3", "x4", "x5", "x6")
    + ("dx1", "dx2", "dx3", "dx4", "dx5", "dx6")
    + tuple(f"u{i}" for i in range(1, 17))
)
EARLY_EXIT = Block(
    "early exit",
    "a walker back on its limit cycle retires as walking (section inputs ref_*, inv_*)",
    inputs=(
        Input("settle_from", NEVER_S, "s, leg A touchdowns from this time on are compared"),
        Input("settle_eps", 0.0, "1, scaled distance from the cycle's section state (0: off)"),
        Input("settle_k", 1e9, "retire after this many consecutive close touchdowns"),
    ),
    slots=(
        ("n_close", "consecutive leg A touchdowns near the cycle's section state"),
        ("settled", "1: back on the limit cycle, retired as walking (early exit)"),
        ("last_dist", "1, scaled distance at the last leg A touchdown after settle_from"),
    ),
)
