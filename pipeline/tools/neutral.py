"""The neutral states φ_b and φ_f under a sustained perturbation: `flexwalk neutral`.

The seed's walking band [φ_b, φ_f] is the range of a constant φ_c that walks steadily; it
says perturbations shift it ("surfacing of the neutral state"). Here, for each size of one
sustained perturbation kind (a sustained force, or an ankle impairment for the rest of the
run), a walker holds φ_c constant from t = 0, the perturbation begins at `onset_s`, and it
walks steadily when it is still walking `steady_s` later (`pipeline.stages.classify`). A coarse scan
of φ_c finds the walking set; bisection then refines the edges of the walking interval that
holds the normal φ_c (or, where the normal φ_c falls, the widest one). All walkers of one
step run in one batched kernel call.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from kernels import batch
from kernels.backend import Backend
from kernels.layout import HIP_X, NEVER_S, REST_OF_RUN_S
from kernels.params import PI, Reading
from pipeline import scenario
from pipeline.axes import AXIS, PARAM_PREFIX, Axis, perturbation_axes
from pipeline.stages.classify import Thresholds, outcome, summarize


def _sustained(a: Axis) -> bool:
    """A perturbation that, once begun, lasts to the end of a run by default."""
    return a.lasts is None or AXIS[a.lasts].default >= REST_OF_RUN_S


# kind -> (unit, what a size means): the axis table's perturbations that last the whole run
KINDS = {a.name: (a.unit, a.doc) for a in perturbation_axes() if _sustained(a)}


@dataclass(frozen=True)
class NeutralSettings:
    """The protocol (SI units)."""

    onset_s: float = 10.0  # s, the perturbation begins (phi_c constant from t = 0)
    steady_s: float = 20.0  # s, walking this long after onset counts as steady
    phi_lo: float = -0.15 * PI  # rad, scanned range of phi_c
    phi_hi: float = 0.15 * PI  # rad
    n_scan: int = 31  # coarse scan points
    n_bisect: int = 6  # bisection steps per edge (range / 30 / 2^6 = 1.6e-4 pi)
    dt: float = 5e-4  # s
    # measure each edge again at dt / 2 and with a 1.5x longer steady_s (`edge_sensitivity`):
    # the resolution the chaos at the edge supports
    sensitivity: bool = False


def _walks(
    reading: Reading,
    backend: Backend,
    kind: str,
    sizes: np.ndarray,
    phis: np.ndarray,
    st: NeutralSettings,
    phi_m: np.ndarray | None = None,
    window: np.ndarray | None = None,
) -> np.ndarray:
    """Walking (bool) of walkers with constant phi_c `phis` (rad) under `kind` of `sizes`;
    with `phi_m`, phi_c switches to it at onset for `window` s (the rescue test)."""
    n = len(phis)
    values: dict = {kind: sizes, f"{PARAM_PREFIX}phi_normal": phis, "window_s": 0.0}
    if phi_m is not None:
        values.update(phi_m=phi_m, window_s=window)
    cols = scenario.walker_columns(values, n)
    on, t_stat = np.full(n, st.onset_s), np.full(n, st.onset_s + 5.0)
    s, d = batch.initial(reading, n)
    th = Thresholds()
    n0 = int(round(st.onset_s / st.dt))
    n1 = int(round((st.onset_s + st.steady_s) / st.dt)) - n0
    p, e = scenario.kernel_inputs(reading, cols, on, t_stat=t_stat)  # terrain: not yet placed
    s, d, _ = backend.simulate(reading, s, p, e, d, n0, st.dt, h_fall=th.h_fall_m)
    p, e = scenario.kernel_inputs(reading, cols, on, x_onset=s[:, HIP_X], t_stat=t_stat)
    s, d, _ = backend.simulate(reading, s, p, e, d, n1, st.dt, h_fall=th.h_fall_m)
    return outcome(summarize(s, d, p), th) == "walking"


def protocol_phi_f(
    reading: Reading,
    backend: Backend,
    switch_s: float = 5.0,
    st: NeutralSettings = NeutralSettings(),
) -> dict:
    """φ_f (π rad) of the unperturbed walker under two protocols: φ_c constant from t = 0,
    and φ_c normal until `switch_s`, then constant (switched by the phi_m input). Both by
    the same scan and bisection over [0, 0.15π], walking `steady_s` after `st.onset_s`."""
    grid = np.linspace(0.0, st.phi_hi, st.n_scan)
    normal = reading.params.phi_normal

    def walks(phis: np.ndarray, switched: bool) -> np.ndarray:
        n = len(phis)
        s, d = batch.initial(reading, n)
        if switched:  # phi_c normal until switch_s, then phi_m for the rest of the run
            cols = scenario.walker_columns({"phi_m": phis, "window_s": REST_OF_RUN_S}, n)
            on = np.full(n, switch_s)
        else:  # phi_c constant from t = 0: the normal angle itself, no window
            cols = scenario.walker_columns({f"{PARAM_PREFIX}phi_normal": phis, "window_s": 0.0}, n)
            on = np.full(n, NEVER_S)
        p, e = scenario.kernel_inputs(reading, cols, on, t_stat=np.full(n, st.onset_s))
        th = Thresholds()
        n_steps = int(round((st.onset_s + st.steady_s) / st.dt))
        s, d, _ = backend.simulate(reading, s, p, e, d, n_steps, st.dt, h_fall=th.h_fall_m)
        return outcome(summarize(s, d, p), th) == "walking"

    out = {}
    for name, switched in (("constant_from_start", False), (f"switched_at_{switch_s:g}s", True)):
        ok = walks(grid, switched)
        _, j = _interval(grid, ok, normal) or (0, 0)
        lo, hi = grid[j], grid[min(j + 1, len(grid) - 1)]
        for _ in range(st.n_bisect + 2):
            mid = (lo + hi) / 2
            if walks(np.array([mid]), switched)[0]:
                lo = mid
            else:
                hi = mid
        out[name] = float(lo / PI)
    out["difference_over_pi"] = out["constant_from_start"] - out[f"switched_at_{switch_s:g}s"]
    out["resolution_over_pi"] = float((grid[1] - grid[0]) / PI / 2 ** (st.n_bisect + 2))
    return out


def band_figure(results: list[dict], path) -> None:
    """[φ_b, φ_f] against the size, one panel per kind, the normal φ_c as a line; every
    interval of each size's walking set as a bar (islands apart from the band too)."""
    # deferred: loads PIL, matplotlib
    import matplotlib

    matplotlib.use("Agg")
    # deferred: loads PIL, matplotlib
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.6), squeeze=False)
    for ax, r in zip(axes[0], results, strict=True):
        x = np.array([b["size"] for b in r["bands"]])
        lo = np.array(
            [
                np.nan
                if b["phi_b_over_pi"] is None and not b["band_open_below"]
                else (r["protocol"]["phi_lo"] if b["band_open_below"] else b["phi_b_over_pi"])
                for b in r["bands"]
            ],
            dtype=float,
        )
        hi = np.array(
            [np.nan if b["phi_f_over_pi"] is None else b["phi_f_over_pi"] for b in r["bands"]],
            dtype=float,
        )
        ax.fill_between(x, lo, hi, color="tab:green", alpha=0.3, label="walks (constant φ_c)")
        ax.plot(x, hi, "g^-", ms=4, label="φ_f")
        ax.plot(
            x,
            np.where([b["band_open_below"] for b in r["bands"]], np.nan, lo),
            "gv-",
            ms=4,
            label="φ_b",
        )
        ax.axhline(r["phi_normal_over_pi"], color="k", ls=":", label="normal φ_c")
        for b in r["bands"]:  # every interval of the walking set, islands included
            for lo_i, hi_i in b.get("walking_set_over_pi", []):
                ax.plot([b["size"]] * 2, [lo_i, hi_i], color="tab:green", lw=3, alpha=0.8)
            if b.get("rescue_rest_of_run", {}).get("walks"):
                ax.plot(b["size"], b["rescue_rest_of_run"]["phi_m_over_pi"], "r*", ms=9)
        ax.set_xlabel(f"{r['kind']} ({r['unit']})")
        ax.set_title(f"{r['model']}: band under {r['kind']}", fontsize=9)
    axes[0][0].set_ylabel("φ_c (π rad); ★: held φ_m that rescues")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def walking_set(
    phis: np.ndarray, ok: np.ndarray, band: tuple[float, float] | None = None
) -> list[list[float]]:
    """The walking set of a constant φ_c as a list of intervals [lo, hi] (rad): every run
    of walking scan points, its ends the outermost walking points (each edge known to one
    scan step); `band` (the bisected [φ_b, φ_f]) replaces the ends of the run it lies in.
    It is a set, not one interval: islands walk apart from the band (issue 24)."""
    out = []
    for i, j in _runs(ok):
        lo, hi = float(phis[i]), float(phis[j])
        if band is not None and band[0] <= hi and band[1] >= lo:  # the band's own run
            lo, hi = min(lo, band[0]), max(hi, band[1])
        out.append([lo, hi])
    return out


def _runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [i, j] of the runs of consecutive True values of `ok`."""
    runs, i = [], 0
    while i < len(ok):
        if ok[i]:
            j = i
            while j + 1 < len(ok) and ok[j + 1]:
                j += 1
            runs.append((i, j))
            i = j + 1
        else:
            i += 1
    return runs


def _interval(phis: np.ndarray, ok: np.ndarray, normal: float) -> tuple[int, int] | None:
    """Index range [i, j] of the walking run holding `normal` (else the longest run)."""
    runs = _runs(ok)
    if not runs:
        return None
    for i, j in runs:
        if phis[i] <= normal <= phis[j]:
            return i, j
    return max(runs, key=lambda r: r[1] - r[0])


def _bisect(reading, backend, kind, sizes, inside, outside, st, steps) -> tuple:
    """Refine brackets (`inside` walks, `outside` falls; rad, NaN: none) of every size at
    once, `steps` times."""
    inside, outside = inside.copy(), outside.copy()
    for _ in range(steps):
        mid = (inside + outside) / 2
        live = np.isfinite(mid)
        w = np.zeros(len(mid), dtype=bool)
        if live.any():
            w[live] = _walks(reading, backend, kind, sizes[live], mid[live], st)
        inside = np.where(live & w, mid, inside)
        outside = np.where(live & ~w, mid, outside)
    return inside, outside


def edge_sensitivity(reading, backend, kind, sizes, inside, outside, st, margin) -> dict:
    """Each edge (brackets `inside`/`outside`, rad, of `sizes`) measured again at dt / 2 and
    with a 1.5x longer steady stretch, from a bracket widened by `margin` rad on each side:
    the shifts (rad; NaN where the widened bracket no longer brackets: the edge moved by
    more than `margin`, or the set is not an interval there) and the resolution that they
    support (the largest shift, at least the bisection's)."""
    direction = np.sign(outside - inside)
    out: dict = {}
    for name, alt in (
        ("dt_half", replace(st, dt=st.dt / 2)),
        ("steady_x1.5", replace(st, steady_s=st.steady_s * 1.5)),
    ):
        a_in, a_out = inside - direction * margin, outside + direction * margin
        live = np.isfinite(a_in) & np.isfinite(a_out)
        both = np.concatenate([a_in, a_out])
        lv = np.concatenate([live, live])
        w = np.zeros(len(both), dtype=bool)
        if lv.any():
            w[lv] = _walks(reading, backend, kind, np.tile(sizes, 2)[lv], both[lv], alt)
        ok = live & w[: len(sizes)] & ~w[len(sizes) :]
        a_in, a_out = np.where(ok, a_in, np.nan), np.where(ok, a_out, np.nan)
        steps = st.n_bisect + int(np.ceil(np.log2(max(1.0, 2 * margin / np.nanmax(
            np.abs(outside - inside), initial=1e-12)))))  # fmt: skip
        e_in, _ = _bisect(reading, backend, kind, sizes, a_in, a_out, alt, steps)
        out[name] = np.where(ok, e_in - inside, np.nan)
    return out


def _sensitivity_rows(shifts: dict, k: int, z: int, resolution: float) -> dict:
    """Per edge of size `k`: its shift (π rad) at each alternative setting (None: beyond the
    widened bracket), and the resolution those support (π rad; None: not bounded)."""
    out = {}
    for edge, j in (("phi_b", k), ("phi_f", k + z)):
        moved = {name: float(v[j]) for name, v in shifts.items()}
        if all(np.isnan(x) for x in moved.values()):
            continue  # no edge there (open, or no band)
        worst = max((abs(x) for x in moved.values()), default=0.0)
        bounded = not any(np.isnan(x) for x in moved.values())
        out[edge] = {
            "shift_over_pi": {n: None if np.isnan(x) else x / PI for n, x in moved.items()},
            "supported_resolution_over_pi": max(worst, resolution) / PI if bounded else None,
        }
    return out


def _band_row(size, grid, ok, e, lo_in, hi_in, lo_out, hi_out, normal) -> dict[str, Any]:
    """One size's band: phi_b and phi_f over pi (None where the scan found no edge), whether
    it is open at a scan edge, the phi_c that walk, the walking set, and the normal phi_c."""
    return {
        "size": size,
        "phi_b_over_pi": None if e is None or np.isnan(lo_out) else float(lo_in / PI),
        "phi_f_over_pi": None if e is None or np.isnan(hi_out) else float(hi_in / PI),
        "band_open_below": bool(e is not None and np.isnan(lo_out)),
        "band_open_above": bool(e is not None and np.isnan(hi_out)),
        "walks_at_phi_over_pi": [float(g / PI) for g, o in zip(grid, ok, strict=True) if o],
        "walking_set_over_pi": [
            [lo / PI, hi / PI]
            for lo, hi in walking_set(grid, ok, None if e is None else (float(lo_in), float(hi_in)))
        ],
        "normal_walks": bool(
            e is not None and lo_in <= normal <= hi_in and ok[np.argmin(abs(grid - normal))]
        ),
    }


def _rescues(reading, backend, kind, sizes, mids, st, rows) -> None:
    """Whether phi_m at the middle of each shifted band rescues a walker the normal phi_c
    lets fall, for 2 s and for the rest of the run; written into its row."""
    normal = reading.params.phi_normal
    for label, win in (("rescue_2s", 2.0), ("rescue_rest_of_run", REST_OF_RUN_S)):
        w = _walks(
            reading,
            backend,
            kind,
            sizes,
            np.full(len(sizes), normal),
            st,
            phi_m=mids,
            window=np.full(len(sizes), win),
        )
        for row, m, wk in zip(rows, mids, w, strict=True):
            row[label] = {"phi_m_over_pi": float(m / PI), "walks": bool(wk)}


def neutral_band(
    reading: Reading,
    backend: Backend,
    kind: str,
    sizes: list[float] | np.ndarray,
    st: NeutralSettings = NeutralSettings(),
) -> dict:
    """phi_b and phi_f (rad) for each size of `kind`, the scan, and whether the normal phi_c
    still walks; where it does not, whether a phi_m inside the shifted band rescues (from
    onset, for 2 s and for the rest of the run). Returns the `flexwalk neutral --json`
    object."""
    if kind not in KINDS:
        raise ValueError(f"kind: must be one of {sorted(KINDS)}, got {kind!r}")
    sizes = np.asarray(sizes, dtype=float)
    grid = np.linspace(st.phi_lo, st.phi_hi, st.n_scan)
    normal = reading.params.phi_normal
    z = len(sizes)
    ok = _walks(reading, backend, kind, np.repeat(sizes, len(grid)), np.tile(grid, z), st)
    ok = ok.reshape(z, len(grid))
    edges = [_interval(grid, ok[k], normal) for k in range(z)]
    # bisection on both edges of every size at once: (walks, falls) brackets
    lo_in = np.array([grid[e[0]] if e else np.nan for e in edges])
    lo_out = np.array([grid[e[0] - 1] if e and e[0] > 0 else np.nan for e in edges])
    hi_in = np.array([grid[e[1]] if e else np.nan for e in edges])
    hi_out = np.array([grid[e[1] + 1] if e and e[1] + 1 < len(grid) else np.nan for e in edges])
    both_in, both_out = _bisect(
        reading,
        backend,
        kind,
        np.tile(sizes, 2),
        np.concatenate([lo_in, hi_in]),
        np.concatenate([lo_out, hi_out]),
        st,
        st.n_bisect,
    )
    lo_in, hi_in, lo_out, hi_out = both_in[:z], both_in[z:], both_out[:z], both_out[z:]
    resolution = float((grid[1] - grid[0]) / 2**st.n_bisect)
    shifts: dict = {}
    if st.sensitivity:
        shifts = edge_sensitivity(
            reading, backend, kind, np.tile(sizes, 2), both_in, both_out, st, grid[1] - grid[0]
        )
    rows: list[dict[str, Any]] = []
    for k, size in enumerate(sizes):
        e = edges[k]
        row = _band_row(
            float(size), grid, ok[k], e, lo_in[k], hi_in[k], lo_out[k], hi_out[k], normal
        )
        if shifts:
            row["edge_sensitivity"] = _sensitivity_rows(shifts, k, z, resolution)
        rows.append(row)
    # the rescue: where the normal phi_c falls, switch to the middle of the shifted band
    need = [k for k, r in enumerate(rows) if not r["normal_walks"] and edges[k] is not None]
    if need:
        mids = np.array([(lo_in[k] + hi_in[k]) / 2 for k in need])
        _rescues(reading, backend, kind, sizes[need], mids, st, [rows[k] for k in need])
    return {
        "model": reading.name,
        "kind": kind,
        "unit": KINDS[kind][0],
        "meaning": KINDS[kind][1],
        "protocol": {
            **st.__dict__,
            "phi_lo": st.phi_lo / PI,
            "phi_hi": st.phi_hi / PI,
            "phi_c": "constant from t = 0; the perturbation from onset_s",
        },
        "phi_normal_over_pi": normal / PI,
        "resolution_over_pi": float((grid[1] - grid[0]) / PI / 2**st.n_bisect),
        # the walking set's other intervals (islands) are known to one scan step only
        "scan_step_over_pi": float((grid[1] - grid[0]) / PI),
        "bands": rows,
    }
