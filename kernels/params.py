"""The model's single source of truth: parameters, structural switches and model readings.

`Params` holds every numeric constant of the seed's Appendix B (plus the few constants that
the walking readings add), each with its unit. `Variant` holds the structural switches: the
choices the seed leaves open. A `Reading` bundles both with the neural wiring and the start
state; readings are stored as TOML under ``kernels/models/`` (package data).

Both the Taichi kernel and the NumPy reference read a `Reading`. Every `Params` field is a
per-walker value (one row per walker in the kernel); `Variant` and the wiring are compiled in.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np

from .layout import N_BODY, N_NEURON, N_STATE, U0, V0, S  # noqa: F401
from .validate import InputError, bounded, err, known_keys, load_toml, number, string, table

PI = math.pi


INF = math.inf


def _p(
    default: float, unit: str, doc: str, lo: float = -INF, hi: float = INF, lo_open: bool = False
) -> Any:
    """A parameter with its unit, description and physical bounds (lo, hi; lo exclusive when
    `lo_open`), which readings, sweep axes and calibrations are validated against."""
    meta = {"unit": unit, "doc": doc, "bounds": (lo, hi, lo_open, False)}
    return field(default=default, metadata=meta)


def _pos(default: float, unit: str, doc: str) -> Any:
    return _p(default, unit, doc, 0.0, INF, True)  # > 0


def _nonneg(default: float, unit: str, doc: str) -> Any:
    return _p(default, unit, doc, 0.0, INF, False)  # >= 0


@dataclass(frozen=True)
class Params:
    """Numeric model constants. Defaults are the seed's printed Appendix B values."""

    # Body (Appendix B.1)
    m1: float = _pos(48.0, "kg", "hip point mass")
    m2: float = _pos(7.0, "kg", "thigh A mass")
    m3: float = _pos(4.0, "kg", "shank A mass")
    m4: float = _pos(7.0, "kg", "thigh B mass")
    m5: float = _pos(4.0, "kg", "shank B mass")
    l1: float = _pos(0.4, "m", "thigh A length")
    l2: float = _pos(0.5, "m", "shank A length")
    l3: float = _pos(0.4, "m", "thigh B length")
    l4: float = _pos(0.5, "m", "shank B length")
    grav: float = _pos(9.8, "m/s^2", "gravitational acceleration")
    # Ground contact
    kg: float = _nonneg(30000.0, "N/m", "ground spring")
    bg: float = _nonneg(3000.0, "N s/m", "ground damper")
    # Passive joints
    kr: float = _nonneg(2000.0, "N m/rad", "knee hyperextension stop spring")
    br: float = _nonneg(200.0, "N m s/rad", "knee hyperextension stop damper")
    b: float = _nonneg(1.0, "N m s/rad", "joint viscosity (hip, knee, ankle)")
    # Knee flexion stop (not in the seed; 0 disables it)
    k_kf: float = _nonneg(0.0, "N m/rad", "knee flexion stop spring (departure D3)")
    b_kf: float = _nonneg(0.0, "N m s/rad", "knee flexion stop damper (departure D3)")
    phi_kf: float = _p(0.35, "rad", "knee flexion stop angle (departure D3)")
    # Active torques
    p1: float = _nonneg(21.0, "N m", "hip gain per unit neuron output")
    p2: float = _nonneg(21.0, "N m", "knee gain")
    p3: float = _nonneg(21.0, "N m", "ankle gain (y5)")
    p4: float = _nonneg(5.0, "N m", "ankle gain (y6)")
    pe: float = _nonneg(500.0, "N m/rad^2", "hip limit elastic gain")
    pv: float = _nonneg(50.0, "N m s/rad", "hip limit viscous gain")
    x0: float = _nonneg(0.1 * PI, "rad", "hip limit threshold")
    alpha_l: float = _nonneg(1.0, "1", "ankle torque level, leg A")
    alpha_r: float = _nonneg(1.0, "1", "ankle torque level, leg B")
    # Posture controller (Eq. 2)
    pb1: float = _nonneg(400.0, "N m/rad", "posture spring toward phi_c")
    pb2: float = _nonneg(40.0, "N m s/rad", "posture damper (N m s^2/rad^2 in the literal square)")
    phi_normal: float = _p(0.05 * PI, "rad", "normal knee equilibrium angle phi_c")
    gate_on_delay: float = _nonneg(0.0, "s", "latched gates: delay before the gate opens")
    gate_off_delay: float = _nonneg(
        0.08, "s", "latched gates: gate closes this long after touchdown"
    )
    # Neurons (Eq. 1, Appendix B.2)
    tau: float = _pos(1.0 / 30.0, "s", "tau_i, CPG neurons 1-12 and 13, 15")
    tau_p: float = _pos(10.0 / 3.0, "s", "tau'_i, CPG neurons 1-12 and 13, 15")
    tau_14: float = _pos(1.0 / 100.0, "s", "tau_14 = tau_16")
    tau_p_14: float = _pos(10.0, "s", "tau'_14 = tau'_16")
    posture_time_scale: float = _pos(1.0, "1", "multiplies tau and tau' of neurons 13-16")
    u0: float = _p(0.3, "1", "tonic input")
    u0_13: float = _p(0.0, "1", "added to u0 for posture neurons 13 and 15 (their own tonic input)")
    u0_14: float = _p(0.0, "1", "added to u0 for posture neurons 14 and 16")
    a: float = _pos(0.7, "1", "BVP constant a")
    b_bvp: float = _pos(0.8, "1", "BVP constant b")
    fb_gain: float = _nonneg(1.0, "1", "gain on the sensory feedback F_i of (A1)")
    # A hip-speed sense into the posture neurons (not in the seed; 0 disables it)
    fb_speed_13: float = _p(0.0, "s/m", "input to neurons 13, 15 per m/s of hip speed above v_post")
    fb_speed_14: float = _p(0.0, "s/m", "input to neurons 14, 16 per m/s of hip speed above v_post")
    v_post: float = _nonneg(1.186, "m/s", "hip speed at which the posture speed sense is zero")
    # Contact event detection (not dynamics): debounce of the chattering ground model
    td_min_air: float = _nonneg(0.03, "s", "a touchdown counts after this long airborne")
    td_min_interval: float = _nonneg(0.2, "s", "a leg's touchdowns are at least this far apart")
    # Ground friction (departure D7, docs/MODEL.md): the tangential force is capped at
    # mu_g F_n and the anchor slides; inf is the seed's ground, which grips without limit
    mu_g: float = _pos(INF, "1", "ground friction coefficient (inf: no limit, the seed's ground)")

    def vector(self) -> np.ndarray:
        """The per-walker parameter row, in `PARAM_NAMES` order."""
        return np.array([getattr(self, n) for n in PARAM_NAMES], dtype=np.float64)

    @staticmethod
    def units() -> dict[str, str]:
        return {f.name: f.metadata["unit"] for f in fields(Params)}

    @staticmethod
    def bounds(name: str) -> tuple[float, float, bool, bool]:
        """(lo, hi, lo_open, hi_open) of parameter `name`."""
        return PARAM_FIELDS[name].metadata["bounds"]


PARAM_FIELDS = {f.name: f for f in fields(Params)}
PARAM_NAMES: tuple[str, ...] = tuple(PARAM_FIELDS)
PARAM_INDEX: dict[str, int] = {n: k for k, n in enumerate(PARAM_NAMES)}


class ParamView:
    """Attribute access to one walker's (or a batch's) parameter row by name (`p.m1`)."""

    def __init__(self, values: Any):
        self._values = values

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_") or name not in PARAM_INDEX:
            raise AttributeError(name)
        return self._values[PARAM_INDEX[name]]


GATES = ("literal", "swap", "contact", "swing_extreme", "flexor_offset", "liftoff", "always")


@dataclass(frozen=True)
class Variant:
    """Structural switches: every reading of the seed that is open to choice.

    Defaults are the corrected literal reading; docs/MODEL.md explains each.
    """

    inertia: str = "seed"  # "seed": I = m l^2/3 about the COM; "rod": m l^2/12
    gate: str = "literal"  # which signal opens the posture spring, see GATES
    posture_damping: str = "damper"  # "damper": +pb2*dphi; "literal_square": -pb2*dphi^2
    weight_direction: str = "from_i_to_j"  # or "into_i" (Eq. 1's sum read literally)
    ankle_neurons: str = "5_6"  # T_r3 uses y5, y6; "literal_3_4" uses y3, y4
    # the ground force acts from the step after the contact flag is set ("flag"), or
    # whenever the ankle is below the terrain ("seed", R12)
    contact_force: str = "flag"
    # "smooth": the ground is level, a ramp and a step; "rough": also rough ground's random
    # levels. The backends compile "rough" in only for a batch that has rough ground
    # (`kernels.batch.for_batch`), so level-ground kernels carry none of its cost.
    ground: str = "smooth"
    # "on": the CPG-reset strategy's terms (`equations.cpg_reset`), compiled in only for a
    # batch with a walker whose cpg_reset input is above 0 (`kernels.batch.for_batch`)
    cpg_reset: str = "off"
    # "on": the friction-cone check (`events.friction_peak`, the friction_peak slot), a
    # measurement only (the ground force is unchanged); compiled in only when asked for
    friction: str = "off"
    # "cone": the ground's tangential force is capped at mu F_n and the anchor slides
    # (`body.friction_cone`, departure D7); compiled in only for a batch with a finite
    # friction coefficient (the reading's mu_g, a walker's, or a slippery patch)
    contact_friction: str = "unlimited"

    def __post_init__(self) -> None:
        allowed = {
            "friction": ("off", "on"),
            "contact_friction": ("unlimited", "cone"),
            "ground": ("smooth", "rough"),
            "cpg_reset": ("off", "on"),
            "inertia": ("seed", "rod"),
            "gate": GATES,
            "posture_damping": ("damper", "literal_square"),
            "weight_direction": ("from_i_to_j", "into_i"),
            "ankle_neurons": ("5_6", "literal_3_4"),
            "contact_force": ("flag", "seed"),
        }
        for name, opts in allowed.items():
            if getattr(self, name) not in opts:
                raise ValueError(
                    f"variant.{name}: must be one of {opts}, got {getattr(self, name)!r}"
                )

    @property
    def inertia_factor(self) -> float:
        return 1.0 / 3.0 if self.inertia == "seed" else 1.0 / 12.0


# Appendix B.2 wiring as (from, to, weight), 1-based, the right leg read as the mirror image.
SEED_WEIGHTS: tuple[tuple[int, int, float], ...] = (
    *((i, j, -1.0) for i, j in [(1, 5), (2, 6), (2, 4), (4, 3), (5, 6), (6, 5), (1, 7), (7, 1)]),
    *((i, j, -1.0) for i, j in [(7, 11), (8, 12), (8, 10), (10, 9), (11, 12), (12, 11)]),
    *((i, j, -1.0) for i, j in [(2, 8), (8, 2)]),
    *((i, j, -1.0) for i, j in [(1, 15), (7, 13), (13, 14), (15, 16)]),
    *((i, j, -2.0) for i, j in [(1, 2), (2, 1), (7, 8), (8, 7)]),
    *((i, j, 1.0) for i, j in [(1, 3), (2, 3), (7, 9), (8, 9)]),
)


# The connections the Taichi kernel takes at run time (`kernels.taichi_backend`): the seed's,
# then those the shipped neural readings add. A reading's weight values over this pattern
# are kernel inputs, so a new value never compiles a kernel; a reading with a connection
# outside it compiles once for its own pattern (`weight_pattern`).
WEIGHT_PATTERN: tuple[tuple[int, int], ...] = tuple((i, j) for i, j, _ in SEED_WEIGHTS) + (
    (1, 14),
    (7, 16),
)


def weight_pattern(weights: tuple[tuple[int, int, float], ...]) -> tuple[tuple[int, int], ...]:
    """`WEIGHT_PATTERN`, then any connection of `weights` outside it (sorted)."""
    extra = sorted({(i, j) for i, j, _ in weights} - set(WEIGHT_PATTERN))
    return WEIGHT_PATTERN + tuple(extra)


def weight_vector(
    weights: tuple[tuple[int, int, float], ...], pattern: tuple[tuple[int, int], ...]
) -> np.ndarray:
    """The values of `weights` over `pattern` (0 where a connection is absent)."""
    index = {ij: k for k, ij in enumerate(pattern)}
    out = np.zeros(len(pattern))
    for i, j, w in weights:
        out[index[i, j]] += w
    return out


START_NEURONS = ("given", "rest")


@dataclass(frozen=True)
class Start:
    """Initial state (Appendix B.3: standing, at rest, u1 nudged).

    `neurons` reads B.3's "u_i' = 0, v_i' = 0" (R16): ``"given"`` starts the neurons at `u`,
    `v` as listed (u = v = 0 with u1 = 0.1 by default); ``"rest"`` starts them at the
    network's fixed point for the start posture (every u_i' = v_i' = 0, found by
    `kernels.neural.neural_rest_state`) with `u`, `v` added as offsets (so u1 is nudged by 0.1 there too).
    """

    x3: float = 0.0  # rad
    x4: float = 0.0  # rad
    x5: float = 0.0  # rad
    x6: float = 0.0  # rad
    vx: float = 0.0  # m/s, hip forward speed
    u: tuple[float, ...] = (0.1,) + (0.0,) * 15  # neuron potentials u1..u16
    v: tuple[float, ...] = (0.0,) * 16
    neurons: str = "given"  # or "rest", see the class docstring

    def __post_init__(self) -> None:
        if self.neurons not in START_NEURONS:
            raise ValueError(f"start.neurons: must be one of {START_NEURONS}, got {self.neurons!r}")

    def state(self, p: Params, rest: Callable[[list], tuple] | None = None) -> np.ndarray:
        """Full state vector; the hip height puts the lower ankle on the ground (m). A
        ``"rest"`` start needs `rest`, the solver of the network's fixed point at a posture
        (`kernels.neural.initial_state` passes the reading's)."""
        ya = p.l1 * math.cos(self.x3) + p.l2 * math.cos(self.x4)
        yb = p.l3 * math.cos(self.x5) + p.l4 * math.cos(self.x6)
        s = np.zeros(N_STATE)
        s[:N_BODY] = (0.0, max(ya, yb), self.x3, self.x4, self.x5, self.x6)
        s[S["dx1"]] = self.vx
        u0, v0 = np.zeros(N_NEURON), np.zeros(N_NEURON)
        if self.neurons == "rest":
            if rest is None:
                raise ValueError("a 'rest' start needs the network's fixed-point solver")
            u0, v0 = rest(list(s[:N_BODY]))
        s[U0 : U0 + N_NEURON] = u0 + np.asarray(self.u)
        s[V0 : V0 + N_NEURON] = v0 + np.asarray(self.v)
        return s


@dataclass(frozen=True)
class Reading:
    """A complete model reading: switches, numbers, wiring and start."""

    name: str = "literal"
    description: str = ""
    # "live": a subject of today's configs and docs; "history": kept so that the docs'
    # earlier results can be rerun, used by no shipped sweep (`flexwalk models` shows it)
    status: str = "live"
    variant: Variant = Variant()
    params: Params = Params()
    weights: tuple[tuple[int, int, float], ...] = SEED_WEIGHTS
    start: Start = Start()

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON/TOML-able); `reading_from_dict(r.to_dict()) == r`."""
        d = asdict(self)
        d["weights"] = [list(w) for w in self.weights]
        d["start"] = {k: list(v) if isinstance(v, tuple) else v for k, v in d["start"].items()}
        return d


def _model_dir() -> Path:
    """The shipped readings: package data of `kernels.models` (works from any directory and
    from a non-editable install)."""

    return Path(str(files("kernels.models")))


MODEL_DIR = _model_dir()


READING_STATUS = ("live", "history")


class ReadingError(InputError):
    """A model reading file is malformed; the message names file and field."""


def _weights(src: str, spec: Any, base: tuple) -> tuple[tuple[int, int, float], ...]:
    """The wiring: a full list of [from, to, weight] (as `to_dict` writes it), or a table of
    overrides ``"i->j" = w`` on the seed's weights (0 removes a connection)."""
    if isinstance(spec, list):
        out = []
        for k, w in enumerate(spec):
            if not isinstance(w, list) or len(w) != 3:
                raise err(src, f"weights[{k}]", "must be [from, to, weight]", ReadingError)
            i, j = (
                int(number(src, f"weights[{k}]", x, integer=True, cls=ReadingError)) for x in w[:2]
            )
            out.append((i, j, number(src, f"weights[{k}]", w[2], cls=ReadingError)))
    elif isinstance(spec, dict):
        wmap = {(i, j): w for i, j, w in base}
        for key, v in spec.items():
            m = re.fullmatch(r"\s*(\d+)\s*->\s*(\d+)\s*", key)
            if not m:
                raise err(src, f"weights.{key}", "keys read 'i->j' (from i to j)", ReadingError)
            wmap[int(m.group(1)), int(m.group(2))] = number(
                src, f"weights.{key}", v, cls=ReadingError
            )
        out = [(i, j, w) for (i, j), w in wmap.items() if w != 0.0]
    else:
        raise err(src, "weights", "must be a list of [from, to, weight] or a table", ReadingError)
    for i, j, _ in out:
        if not (1 <= i <= N_NEURON and 1 <= j <= N_NEURON):
            raise err(
                src, "weights", f"neuron numbers are 1..{N_NEURON}, got {i}->{j}", ReadingError
            )
    return tuple(out)


def reading_from_dict(data: dict[str, Any], src: str = "<dict>") -> Reading:
    """Build a `Reading` from parsed TOML (or `Reading.to_dict()`); numbers may be given as
    ``{pi = 0.05}``. Every parameter is checked against its physical bounds. ``base =
    "NAME"`` (a shipped reading, or a path relative to this file) starts from that reading:
    this file's [variant], [params], [start] and [weights] entries replace its own."""
    allowed = {"name", "description", "status", "variant", "params", "start", "weights", "base"}
    known_keys(src, "model", data, allowed, ReadingError)
    base_weights = SEED_WEIGHTS
    if "base" in data:
        parent = _base_reading(src, data["base"])
        pd = parent.to_dict()
        merged = {k: pd[k] for k in ("description", "status")}
        merged.update({k: v for k, v in data.items() if k != "base"})
        for t in ("variant", "params", "start"):
            merged[t] = {**pd[t], **table(src, data, t, ReadingError)}
        data, base_weights = merged, parent.weights
    var = table(src, data, "variant", ReadingError)
    known_keys(src, "variant", var, {f.name for f in fields(Variant)}, ReadingError)
    try:
        variant = Variant(**var)
    except ValueError as e:
        raise ReadingError(f"{src}: {e}") from None
    prm = table(src, data, "params", ReadingError)
    known_keys(src, "params", prm, set(PARAM_NAMES), ReadingError)
    vals = {}
    for k, v in prm.items():
        if isinstance(v, dict) and set(v) == {"pi"}:
            v = number(src, f"params.{k}.pi", v["pi"], cls=ReadingError) * PI
        if v == math.inf and PARAM_FIELDS[k].default == math.inf:  # 'inf': the unlimited default
            vals[k] = math.inf
            continue
        x = number(src, f"params.{k}", v, cls=ReadingError)
        vals[k] = bounded(src, f"params.{k}", x, *Params.bounds(k), cls=ReadingError)
    st = table(src, data, "start", ReadingError)
    known_keys(src, "start", st, {f.name for f in fields(Start)} | {"u_nudge"}, ReadingError)
    sv: dict[str, Any] = {}
    for k, v in st.items():
        if k in ("u", "v"):
            if not isinstance(v, list | tuple) or len(v) != N_NEURON:
                raise err(src, f"start.{k}", f"must be a list of {N_NEURON} numbers", ReadingError)
            sv[k] = tuple(number(src, f"start.{k}", x, cls=ReadingError) for x in v)
        elif k == "u_nudge":
            sv["u"] = (number(src, "start.u_nudge", v, cls=ReadingError),) + (0.0,) * 15
        elif k == "neurons":
            sv[k] = string(src, "start.neurons", v, ReadingError)
            if sv[k] not in START_NEURONS:
                raise err(
                    src, "start.neurons", f"must be one of {START_NEURONS}, got {v!r}", ReadingError
                )
        else:
            sv[k] = number(src, f"start.{k}", v, cls=ReadingError)
    weights = _weights(src, data["weights"], base_weights) if "weights" in data else base_weights
    name = data.get("name", Path(src).stem)
    status = string(src, "status", data.get("status", "live"), ReadingError)
    if status not in READING_STATUS:
        raise err(src, "status", f"must be one of {READING_STATUS}, got {status!r}", ReadingError)
    return Reading(
        name=string(src, "name", name, ReadingError),
        description=string(src, "description", data.get("description", ""), ReadingError),
        status=status,
        variant=variant,
        params=Params(**vals),
        weights=weights,
        start=Start(**sv),
    )


def _base_reading(src: str, base: Any) -> Reading:
    """The reading a file's ``base`` names: a shipped name, or a path relative to `src`."""
    name = string(src, "base", base, ReadingError)
    if Path(name).suffix and not Path(name).is_absolute():
        name = str(Path(src).parent / name)
    try:
        return load_reading(name)
    except ReadingError as e:
        raise ReadingError(f"{src}: base: {e}") from None


def load_reading(name_or_path: str | Path) -> Reading:
    """Load a shipped reading by name (``kernels/models/NAME.toml``) or a TOML file by path;
    errors name the file the user passed."""
    path = Path(name_or_path)
    if not path.suffix:
        path = MODEL_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            raise ReadingError(
                f"{name_or_path}: model reading not found; shipped: {', '.join(reading_names())}"
            )
    if not path.is_file():
        raise ReadingError(f"{path}: model reading not found")
    _, data = load_toml(path, ReadingError)
    return reading_from_dict(data, str(path))


def reading_names() -> list[str]:
    """Names of the shipped model readings."""
    return sorted(p.stem for p in MODEL_DIR.glob("*.toml"))


CALIBRATED_MARK = "CALIBRATED TO THE PAPER'S CLAIMS"  # the header of a CMA-ES-fitted reading


def is_calibrated(name: str) -> bool:
    """A shipped reading fitted to the paper's own push results (its header says so): its
    thresholds are not independent evidence for the paper."""
    path = MODEL_DIR / f"{name}.toml"
    return path.is_file() and CALIBRATED_MARK in path.read_text()


def with_params(r: Reading, **kw: float) -> Reading:
    """A copy of `r` with some parameters replaced."""
    return replace(r, params=replace(r.params, **kw))


# The paper's model: the posture controller made of neurons (neurons 13-16 time the knee
# spring, docs/findings/neural-gate.md). `walking`, whose gate is a kinematic latch, is the
# named comparison (docs/REPRODUCTION.md).
DEFAULT_READING = "walking-neural"
