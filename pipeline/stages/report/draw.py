"""Drawing single walkers from their traces (matplotlib): stick figures and knee angles.

Pure drawing: `flexwalk simulate --plot` and the report's Fig. 3 both use it, and neither
simulates anything here.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from kernels.blocks.biped import BIPED
from kernels.params import PI
from pipeline.axes import FORCE, phi_normal_default, policy_of
from pipeline.stages.report.style import LEG_COLORS, push_color


def touchdowns(trace: pd.DataFrame, leg: str = "a") -> np.ndarray:
    """Debounced touchdown times (s) of one leg, read off the trace."""
    t = trace[f"t_td_{leg}"].to_numpy()
    return np.unique(t[t > 0])


def pose(r) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """A trace row's hip point (m) and each leg's (thigh, shank) angles (rad), by the
    described body (`kernels.blocks.biped.BIPED`)."""
    hip = np.array([float(r[BIPED.hip_x]), float(r[BIPED.hip_y])])
    return hip, [(float(r[g.thigh]), float(r[g.shank])) for g in BIPED.legs]


def posture_neurons(trace: pd.DataFrame, leg: str) -> tuple[pd.Series, pd.Series]:
    """The potentials of the posture neurons gating leg `leg`'s knee (Eq. 2) in a trace."""
    i, j = BIPED.leg(leg).posture
    return trace[f"u{i}"], trace[f"u{j}"]


def gate_timing(trace: pd.DataFrame, gate: str, after_s: float = 20.0) -> tuple[float, float]:
    """(duty, lead in s) of leg A's posture gate after `after_s` (s): the fraction of the time
    the knee spring is switched on, by the gate a reading uses (`Variant.gate`: the seed's
    g(g(u13) - g(u14)) for "literal" and "swap", the kinematic latch otherwise), and the
    median time from its opening to the touchdown it precedes (NaN: none)."""
    t = trace.t_s.to_numpy()
    if gate in ("literal", "swap"):
        up, down = posture_neurons(trace, "a")
        on = ((up > 0) & ~(down > 0)).to_numpy()
    else:
        on = (trace.latch_a > 0.5).to_numpy()
    tds = touchdowns(trace, "a")
    tds = tds[tds > after_s]
    opens = t[1:][on[1:] & ~on[:-1]]
    leads = [x - opens[opens < x].max() for x in tds if (opens < x).any()]
    return float(on[t > after_s].mean()), float(np.median(leads)) if leads else float("nan")


STICK_WINDOW_S = 6.0  # s of stick figures in `plot_walker`: more is unreadable


def plot_walker(trace: pd.DataFrame, summary: dict, path: str, title: str = "") -> None:
    """Stick figure (like the seed's Fig. 3a) and knee angle with BSP marks (Fig. 3b)."""
    # deferred: loads PIL, matplotlib
    import matplotlib

    matplotlib.use("Agg")
    # deferred: loads PIL, matplotlib
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 6.5), gridspec_kw={"height_ratios": [1.1, 1]})
    sticks, span = trace, ""
    t0, t1 = float(trace.t_s.iloc[0]), float(trace.t_s.iloc[-1])
    if t1 - t0 > STICK_WINDOW_S:  # a long walk: sticks for a readable window only
        on = (summary.get("push") or {}).get("onset_s")
        a = on - 1.0 if on is not None and t0 <= on <= t1 else t1 - STICK_WINDOW_S
        sticks = trace[(trace.t_s >= a) & (trace.t_s <= a + STICK_WINDOW_S)]
        span = f" (sticks {a:.1f}-{a + STICK_WINDOW_S:.1f} s)"
    draw_sticks(ax1, sticks, summary)
    ax1.set_title((title or f"{summary['model']}: {summary['outcome']}") + span)
    draw_knee(ax2, trace, summary)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_sticks(
    ax, trace: pd.DataFrame, summary: dict, every_s: float = 0.1, lengths=(0.4, 0.5, 0.4, 0.5)
) -> None:
    """Stick figures every `every_s` (s); `lengths` (m): thigh A, shank A, thigh B, shank B."""
    t = trace.t_s.to_numpy()
    idx = np.searchsorted(t, np.arange(t[0], t[-1], every_s))
    for i in idx:
        hip, (a, b) = pose(trace.iloc[i])
        legs = (
            (*a, lengths[0], lengths[1], LEG_COLORS["a"]),
            (*b, lengths[2], lengths[3], LEG_COLORS["b"]),
        )
        for th, sh, lt, ls, col in legs:
            knee = hip + lt * np.array([np.sin(float(th)), -np.cos(float(th))])
            ank = knee + ls * np.array([np.sin(float(sh)), -np.cos(float(sh))])
            ax.plot(*np.c_[hip, knee, ank], color=col, lw=0.6, alpha=0.8)
    on = (summary.get("push") or {}).get("onset_s")
    if on is not None and on <= t[-1]:
        x_on = float(np.interp(on, t, trace[BIPED.hip_x]))
        ax.axvline(x_on, color="k", lw=1.2)
    ax.axhline(0, color="0.3", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_knee(ax, trace: pd.DataFrame, summary: dict) -> None:
    t = trace.t_s.to_numpy()
    ax.plot(t, trace.knee_a_rad / PI, color=LEG_COLORS["a"], lw=1, label="knee A φ")
    tds = touchdowns(trace, "a")
    tds = tds[tds >= t[0]]
    if len(tds):
        ax.plot(
            tds, np.interp(tds, t, trace.knee_a_rad) / PI, "o", color="k", ms=3.5, label="φ at BSP"
        )
    push = summary.get("push") or {}
    on = push.get("onset_s")
    phi_n = summary.get("phi_normal_rad", phi_normal_default())
    if on is not None:  # the push's span, in its direction's colour
        span = (on, on + push["duration_s"])
        ax.axvspan(*span, color=push_color(push.get(FORCE, 0.0)), alpha=0.15, label="push")
    if policy_of(push).commands and "phi_cmd_rad" in trace:
        cmd = trace.phi_cmd_rad.fillna(phi_n).where(t >= (on if on is not None else 0), phi_n)
        ax.step(t, cmd / PI, ":", where="post", color="k", label="φ_c (speed policy)")
    elif on is not None:
        tt = np.array([t[0], on, on, on + push["window_s"], on + push["window_s"], t[-1]])
        pm = push["phi_m_rad"]
        ax.plot(
            tt, np.array([phi_n, phi_n, pm, pm, phi_n, phi_n]) / PI, ":", color="k", label="φ_c"
        )
    else:
        ax.axhline(phi_n / PI, ls=":", color="k", label="φ_c")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("knee angle φ (π rad)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=10, frameon=False)


def walker_summary(g: pd.DataFrame) -> dict:
    """The drawing helpers' summary of one recorded Fig. 3 walker (rows of ``_fig3.parquet``)."""
    r = g.iloc[0]
    return {
        "outcome": r.outcome,
        "phi_normal_rad": float(r.phi_normal_rad),
        "push": {
            "onset_s": float(r.onset_s),
            "duration_s": float(r.push_duration_s),
            "window_s": float(r.window_s),
            "phi_m_rad": float(r.phi_m_rad),
        },
    }


def animate_walker(
    trace: pd.DataFrame,
    summary: dict,
    path: str,
    reading=None,
    fps: int = 25,
    max_s: float = 30.0,
) -> None:
    """A stick-figure animation (GIF, matplotlib.animation with Pillow) of the first `max_s`
    s of the trace, in real time at `fps` frames per second; the camera follows the hip."""
    # deferred: loads PIL, matplotlib
    import matplotlib

    matplotlib.use("Agg")
    # deferred: loads PIL, matplotlib
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    p = reading.params if reading is not None else None
    lengths = (p.l1, p.l2, p.l3, p.l4) if p is not None else (0.4, 0.5, 0.4, 0.5)
    t = trace.t_s.to_numpy()
    frames = np.searchsorted(t, np.arange(t[0], min(t[-1], t[0] + max_s), 1.0 / fps))
    fig, ax = plt.subplots(figsize=(5, 3.4))
    (leg_a,) = ax.plot([], [], "-o", color=LEG_COLORS["a"], lw=2, ms=3, label="leg A")
    (leg_b,) = ax.plot([], [], "-o", color=LEG_COLORS["b"], lw=2, ms=3, label="leg B")
    ax.axhline(0, color="0.3", lw=1)
    ax.set_ylim(-0.1, 1.2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=10, frameon=False)
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes, fontsize=10, va="top")
    on = (summary.get("push") or {}).get("onset_s")

    def draw(i: int):
        r = trace.iloc[i]
        hip, (a, b) = pose(r)
        for line, (th, sh), (lt, ls) in ((leg_a, a, lengths[:2]), (leg_b, b, lengths[2:])):
            knee = hip + lt * np.array([np.sin(th), -np.cos(th)])
            ank = knee + ls * np.array([np.sin(sh), -np.cos(sh)])
            line.set_data(*np.c_[hip, knee, ank])
        ax.set_xlim(hip[0] - 1.0, hip[0] + 1.0)
        pushing = on is not None and on <= r.t_s < on + summary["push"]["duration_s"]
        label.set_text(f"{summary['model']}  t = {r.t_s:5.2f} s" + ("  PUSH" if pushing else ""))
        return leg_a, leg_b, label

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
