"""The φ_c policies: how the knee's equilibrium angle at BSP is set (`control.phi_c`).

A policy is one `Policy` in `POLICIES`: its name (a choice of the ``phi_c_policy`` axis; the
kernel's code for it is its index here, the experiment input ``policy``), its block (the
inputs and discrete slots it adds), the φ_c it commands from onset on, and what it does at
a touchdown and once a step. The first, ``window``, is the paper's: φ_m for window_s after
onset, φ_normal otherwise; every other policy's φ_c replaces it from onset on.

Its functions read the rows by name: `ex` and `dx` are `kernels.layout`'s EXP and D (the
column of each experiment input and discrete slot), which the caller passes, since the
layout is built from these blocks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from kernels.blocks import Block, Input
from kernels.ops import ONSET_EPS, TINY, Num, let, select, step

SELECT = Block(
    "policy",
    "which φ_c policy a walker runs: its index in `POLICIES`",
    inputs=(Input("policy", 0.0, "the φ_c policy's index in `blocks.policy.POLICIES`"),),
)
WINDOW = Block(
    "policy: window",
    "the paper's: φ_m in [onset, onset + window), φ_normal otherwise",
    inputs=(
        Input("phi_m", 0.0, "rad, knee equilibrium angle during the window"),
        Input("window", 0.0, "s, length of the phi_m window"),
    ),
)
SPEED = Block(
    "policy: speed",
    "φ_c from the body speed at each BSP (the seed's outlook)",
    inputs=(
        Input("speed_gain", 0.0, "rad per m/s: phi_c = phi_normal - speed_gain (v - v_ref)"),
        Input("speed_gain_slow", 0.0, "rad per m/s: the gain while v < v_ref"),
        Input("speed_tau", 0.0, "s: > 0, v is the hip speed low-passed; 0: the step's"),
        Input("v_ref", 0.0, "m/s, the speed policy's reference speed"),
        Input("phi_c_min", -math.pi, "rad, the speed policy's clamp"),
        Input("phi_c_max", math.pi, "rad"),
    ),
    slots=(
        ("v_step", "m/s, hip speed over the last step (touchdown to touchdown)"),
        ("phi_cmd", "rad, the speed policy's phi_c, set at each touchdown (BSP)"),
        ("cmd_set", "1 once phi_cmd holds a measured step"),
        ("v_filt", "m/s, the hip speed low-passed with time constant speed_tau"),
    ),
    settle=("phi_cmd", "v_filt"),
)


def window_phi_c(t: Num, e: list, p: Any, d: list | None, ex: dict, dx: dict) -> Num:
    """The window policy's φ_c (rad): φ_m in [onset, onset + window), else φ_normal."""
    on = e[ex["onset"]]
    inwin = step(t - on + ONSET_EPS) * step(on + e[ex["window"]] - t)
    return select(inwin, e[ex["phi_m"]], p.phi_normal)


def speed_phi_c(t: Num, e: list, p: Any, d: list, ex: dict, dx: dict) -> Num:
    """The speed policy's φ_c (rad): the command the last touchdown set (φ_normal before
    the first measured step)."""
    return select(d[dx["cmd_set"]], d[dx["phi_cmd"]], p.phi_normal)


def speed_command(
    x_hip: Num, interval: Num, real: Num, e: list, d: list, p: Any, ex: dict, dx: dict
) -> tuple:
    """The speed policy's φ_c (rad), decided at a touchdown (BSP) `real` (1) that ends a
    step of `interval` s with the hip at `x_hip` m: (the step's mean hip speed in m/s, the
    command). v is that speed, or the low-passed hip speed (speed_tau > 0, a leaky-integrator
    sensor); phi_c = phi_normal - gain (v - v_ref), with speed_gain_slow below v_ref,
    clamped to [phi_c_min, phi_c_max]."""
    v_new = let((x_hip - d[dx["x_last_td"]]) / (interval + (1.0 - real)))
    v_est = select(step(e[ex["speed_tau"]]), d[dx["v_filt"]], v_new)
    dv = let(v_est - e[ex["v_ref"]])
    gain = select(step(dv), e[ex["speed_gain"]], e[ex["speed_gain_slow"]])  # asymmetric
    cmd = let(p.phi_normal - gain * dv)
    lo, hi = e[ex["phi_c_min"]], e[ex["phi_c_max"]]
    cmd = let(select(step(lo - cmd), lo, cmd))  # the clamp
    cmd = let(select(step(cmd - hi), hi, cmd))
    return v_new, cmd


def speed_touchdown(
    d: list, td: Num, x_hip: Num, t: Num, e: list, p: Any, ex: dict, dx: dict
) -> list:
    """At a touchdown `td` (0/1) with one before it, not in this same step (both feet
    landing at once): the step's hip speed and the command it sets."""
    interval = let(t - d[dx["t_last_td"]])
    real = let(td * step(d[dx["t_last_td"]] + 100.0) * step(interval - TINY))
    v_new, cmd = speed_command(x_hip, interval, real, e, d, p, ex, dx)
    d[dx["v_step"]] = select(real, v_new, d[dx["v_step"]])
    d[dx["phi_cmd"]] = select(real, cmd, d[dx["phi_cmd"]])
    d[dx["cmd_set"]] = select(real, 1.0, d[dx["cmd_set"]])
    return d


def speed_each_step(d: list, dt: Num, e: list, vx: Num, ex: dict, dx: dict) -> list:
    """The low-passed hip speed `vx` (m/s): tau dv/dt = vx - v, one implicit Euler step."""
    d[dx["v_filt"]] = d[dx["v_filt"]] + dt / (e[ex["speed_tau"]] + dt) * (vx - d[dx["v_filt"]])
    return d


def speed_label(v: dict, given: set) -> str:
    """The speed policy in words from its inputs `v` (by input name; `given`: those the
    condition sets): its gains, and its clamp where the condition sets one."""
    g, slow = v["speed_gain"], v["speed_gain_slow"]
    same = "speed_gain_slow" not in given or slow == g or math.isnan(slow)
    gains = f"{g:g}" if same else f"{g:g} (slower: {slow:g})"
    clamp = ""
    if given & {"phi_c_min", "phi_c_max"}:
        lo, hi = v["phi_c_min"] / math.pi, v["phi_c_max"] / math.pi
        clamp = f", clamp [{lo:.3g}π, {hi:.3g}π]"
    return f"speed policy, gain {gains} rad/(m/s){clamp}"


@dataclass(frozen=True)
class Policy:
    """One φ_c policy. `phi_c(t, e, p, d, ex, dx)`: its φ_c (rad), in force from onset on
    (the window policy's everywhere); `touchdown(d, td, x_hip, t, e, p, ex, dx)` and
    `each_step(d, dt, e, vx, ex, dx)`: its bookkeeping, run for every walker (each reads only its own slots);
    `commands`: its φ_c is a command from the body's state, set at a touchdown (a trace
    records it as phi_cmd; it runs from onset on without a push, and its reference speed
    v_ref, where unset, is the steady gait's); `label(values, given)`: the policy in words
    from its inputs' values (by input name) and the names the condition sets."""

    name: str
    doc: str
    block: Block
    phi_c: Callable[..., Num]
    touchdown: Callable[..., list] | None = None
    each_step: Callable[..., list] | None = None
    commands: bool = False
    label: Callable[[dict, set], str] | None = None


POLICIES: tuple[Policy, ...] = (
    Policy("window", "phi_m for window_s after onset (the paper's)", WINDOW, window_phi_c),
    Policy(
        "speed",
        "at each BSP phi_c = phi_normal - speed_gain (v - v_ref), clamped",
        SPEED,
        speed_phi_c,
        speed_touchdown,
        speed_each_step,
        commands=True,
        label=speed_label,
    ),
)


def names(policies: tuple[Policy, ...] = POLICIES) -> tuple[str, ...]:
    """The policies' names, in code order: the ``phi_c_policy`` axis's choices."""
    return tuple(q.name for q in policies)


def by_name(name: str, policies: tuple[Policy, ...] = POLICIES) -> Policy:
    for q in policies:
        if q.name == name:
            return q
    raise KeyError(f"unknown φ_c policy {name!r}; the policies are {list(names(policies))}")
