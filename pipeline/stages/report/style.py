"""The report's look, decided once: the page's sections, one colour per meaning, the figure
record every figure function returns, saving, and the check that no two labels collide."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kernels.params import PI
from pipeline.stages.classify import OUTCOMES

# Okabe & Ito (2008), colour-blind safe. Each colour keeps one meaning on the whole page:
# forward is vermillion, backward is blue, walking is green.
OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "bluish_green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish_purple": "#CC79A7",
}
COLORS = {
    "walking": OKABE_ITO["bluish_green"],
    "fell_forward": OKABE_ITO["vermillion"],
    "fell_backward": OKABE_ITO["blue"],
    "stopped": OKABE_ITO["orange"],
    "diverged": OKABE_ITO["black"],
}
DIRECTION_COLORS = {"forward": OKABE_ITO["vermillion"], "backward": OKABE_ITO["blue"]}
# the two legs in stick figures, knee traces and the gate figure (the Okabe-Ito pair for
# "one and the other"; a leg is never a direction or an outcome in the same panel)
LEG_COLORS = {"a": OKABE_ITO["sky_blue"], "b": OKABE_ITO["orange"]}


def push_color(force_n: float) -> str:
    """A push's span: vermillion forward, blue backward (`DIRECTION_COLORS`)."""
    return DIRECTION_COLORS["forward" if force_n >= 0 else "backward"]


# the paper's four conditions (analysis.thresholds.PAPER), in every figure that shows them
CONDITION_COLORS = {
    "forward, unmodulated": OKABE_ITO["vermillion"],
    "forward, φ_m = 0": OKABE_ITO["reddish_purple"],
    "backward, unmodulated": OKABE_ITO["blue"],
    "backward, φ_m = 0.08π": OKABE_ITO["sky_blue"],
}
# other conditions (controller policies): a fixed order, "no modulation" always black
POLICY_COLORS = ("orange", "sky_blue", "bluish_green", "reddish_purple", "yellow", "blue")


def policy_color(label: str, labels: list[str]) -> str:
    """The colour of a controller condition among the sorted `labels` of a page."""
    if label == "no modulation":
        return OKABE_ITO["black"]
    others = [x for x in sorted(labels) if x != "no modulation"]
    return OKABE_ITO[POLICY_COLORS[others.index(label) % len(POLICY_COLORS)]]


# (key, heading): the page's sections in order; a dataset without the data of a section has
# no such section
SECTIONS = (
    ("paper", "The paper's experiment"),
    ("maps", "Robustness maps: P(walk) over push force × onset phase"),
    ("phim", "Robustness over φ_m"),
    ("phase", "The onset phase and the push duration"),
    ("kinds", "Perturbation kinds"),
    ("rough", "Rough ground: steps to fall"),
    ("friction", "Ground friction: the push on a finite friction cone"),
    ("policy", "Controller policies"),
    ("boundary", "Boundary walkers"),
    ("outcomes", "Outcomes and every threshold"),
    ("provenance", "Provenance"),
)


@dataclass(frozen=True)
class Figure:
    """One figure of the page: its file, where it goes and what it says."""

    file: str  # the PNG, relative to the report
    section: str  # a key of SECTIONS
    title: str
    caption: str  # what is plotted over what, what a band or bar is (plain text)
    svg: bool = False  # an SVG twin beside the PNG


# what every figure function saves; tests read it (`save` fills it)
TEXT_OVERLAPS: dict[str, list[tuple[str, str]]] = {}
MIN_FONT_PT = 10.0  # pt, at the report's display size (the PNG's dpi): readable in a talk
FONT_SIZES: dict[str, float] = {}  # the smallest text of each saved figure, pt


def pi_text(x: float) -> str:
    """An angle in rad as a multiple of pi."""
    return f"{x / PI:.2f}π"


def val_text(v) -> str:
    return f"{v:g}" if isinstance(v, float | np.floating) else str(v)


def slug(v) -> str:
    return "".join(ch if ch.isalnum() or ch in "-._" else "-" for ch in str(v))


def plt():
    # deferred: loads PIL, matplotlib
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["svg.hashsalt"] = "flexwalk"  # stable SVG ids: same data, same file
    matplotlib.rcParams["font.size"] = MIN_FONT_PT  # every text of the report at least this
    # deferred: loads PIL, matplotlib
    import matplotlib.pyplot as pyplot

    return pyplot


def _drawn_texts(fig) -> list:
    """The texts `fig` draws: every visible Text but tick labels, and the tick labels of
    the ticks inside their axis's view (matplotlib keeps others, undrawn)."""
    # deferred: loads PIL, matplotlib
    from matplotlib.text import Text

    tick_labels, shown = set(), []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            span = (hi - lo) * 1e-9
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                for lab in (tick.label1, tick.label2):
                    tick_labels.add(id(lab))
                    if lo - span <= tick.get_loc() <= hi + span and tick.get_visible():
                        shown.append(lab)
    rest = [t for t in fig.findobj(Text) if id(t) not in tick_labels]
    return [
        t for t in rest + shown if t.get_visible() and t.get_text().strip() and t.get_alpha() != 0
    ]


def text_overlaps(fig, pad_px: float = 0.5) -> list[tuple[str, str]]:
    """Pairs of drawn texts of `fig` whose boxes overlap, and texts cut by the figure's
    edge (paired with "<edge>"), as the figure's own renderer lays them out."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    edge = fig.bbox
    boxes = []
    for t in _drawn_texts(fig):
        b = t.get_window_extent(r)
        if b.width > 0 and b.height > 0:
            boxes.append((t.get_text(), b))
    out = []
    for i, (ta, a) in enumerate(boxes):
        if (
            a.x0 < edge.x0 - pad_px
            or a.x1 > edge.x1 + pad_px
            or a.y0 < edge.y0 - pad_px
            or a.y1 > edge.y1 + pad_px
        ):
            out.append((ta, "<edge>"))
        for tb, b in boxes[i + 1 :]:
            w = min(a.x1, b.x1) - max(a.x0, b.x0)
            h = min(a.y1, b.y1) - max(a.y0, b.y0)
            if w > pad_px and h > pad_px:
                out.append((ta, tb))
    return out


def save_panels(fig, axs, ylabel: str, out: Path, name: str) -> str:
    """A row of panels `axs` (1 x n, sharing y): `ylabel` on the first, the legend right of
    the last, laid out and saved as `name` (`save`)."""
    axs[0][0].set_ylabel(ylabel, fontsize=10)
    axs[0][-1].legend(fontsize=10, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    return save(fig, out, name)


# The report's styles: "report" for the page; "talk" for slides (`flexwalk report --style
# talk`): every text TALK_FONT times larger and every line TALK_LINE times thicker, the
# figure as much wider (a legend beside the panels keeps its room) and a little taller, so
# that text is larger against the panels' height; then grown, a tenth at a time up to
# TALK_GROW_MAX, until no two texts collide
STYLE = {"name": "report"}
TALK_FONT, TALK_LINE, TALK_GROW_MAX = 1.4, 1.6, 1.6
TALK_WIDE, TALK_TALL = 1.4, 1.1  # the figure's width and height, against the report's


def set_style(name: str) -> None:
    """Draw the figures that follow in style `name` ("report" or "talk")."""
    if name not in ("report", "talk"):
        raise ValueError(f"style: must be 'report' or 'talk', got {name!r}")
    STYLE["name"] = name


def _talk(fig) -> None:
    """Re-style `fig` for a slide in place (`STYLE`): larger text, thicker lines, laid out
    again and grown until its texts do not collide."""
    # deferred: loads PIL, matplotlib
    from matplotlib.lines import Line2D

    # deferred: loads PIL, matplotlib
    from matplotlib.text import Text

    fig.canvas.draw()  # the ticks exist once drawn
    for ax in fig.axes:  # tick labels through the axis, so that new ticks get the size too
        for axis, which in ((ax.xaxis, "x"), (ax.yaxis, "y")):
            ticks = axis.get_major_ticks()
            if ticks:
                ax.tick_params(
                    axis=which, which="both", labelsize=ticks[0].label1.get_fontsize() * TALK_FONT
                )
    ticks = {
        id(lab)
        for ax in fig.axes
        for axis in (ax.xaxis, ax.yaxis)
        for tk in axis.get_major_ticks() + axis.get_minor_ticks()
        for lab in (tk.label1, tk.label2)
    }
    for t in fig.findobj(Text):
        if id(t) not in ticks:
            t.set_fontsize(t.get_fontsize() * TALK_FONT)
    for ln in fig.findobj(Line2D):
        ln.set_linewidth(ln.get_linewidth() * TALK_LINE)
    w, h = fig.get_size_inches()
    w, h = w * TALK_WIDE, h * TALK_TALL  # a slide is wide: the width keeps up with the text
    grow = 1.0
    while True:
        fig.set_size_inches(w * grow, h * grow)
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        # a figure legend below the panels (`outcome_legend`): keep the panels above it
        low = max((lg.get_window_extent(r).y1 / fig.bbox.height for lg in fig.legends), default=0)
        try:
            fig.tight_layout(rect=(0, min(low + 0.01, 0.4) if low else 0, 1, 1))
        except (ValueError, RuntimeError):  # a layout tight_layout cannot do: keep it
            pass
        if not text_overlaps(fig) or grow >= TALK_GROW_MAX - 1e-9:
            return
        grow += 0.1


def save(fig, out: Path, name: str, svg: bool = False) -> str:
    """Write `name`.png (and .svg), record its text collisions, close it; the PNG's name.
    In the talk style (`set_style`) the figure is re-styled for a slide first."""
    if STYLE["name"] == "talk":
        _talk(fig)
    fig.savefig(out / f"{name}.png", dpi=110)
    TEXT_OVERLAPS[f"{name}.png"] = text_overlaps(fig)
    FONT_SIZES[f"{name}.png"] = min((t.get_fontsize() for t in _drawn_texts(fig)), default=99.0)
    if svg:
        fig.savefig(out / f"{name}.svg", metadata={"Date": None})
    plt().close(fig)
    return f"{name}.png"


def outcome_legend(fig) -> None:
    # deferred: loads PIL, matplotlib
    from matplotlib.patches import Patch

    fig.legend(
        handles=[Patch(color=COLORS[o], label=o.replace("_", " ")) for o in OUTCOMES],
        loc="lower center",
        ncol=5,
        fontsize=10,
        frameon=False,
    )
