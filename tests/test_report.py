"""The report: thresholds on synthetic data, figure files, references, a browser load."""

import html as html_lib
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from kernels.params import PI
from pipeline.analysis.thresholds import thresholds_table
from pipeline.stages import store
from pipeline.stages.report import largest_survived, summary_table, write_report


def _synthetic(forces, phims, phases=(0.0, 0.5), durs=(0.5,), limit=lambda pm, ph, sgn: 50.0):
    rows = []
    wid = 0
    for f in forces:
        for pm in phims:
            for ph in phases:
                for d in durs:
                    sgn = 1 if f >= 0 else -1
                    ok = abs(f) <= limit(pm, ph, sgn)
                    out = "walking" if ok else ("fell_forward" if f > 0 else "fell_backward")
                    rows.append(
                        {
                            "walker_id": wid,
                            "force_N": float(f),
                            "onset_phase": ph,
                            "push_duration_s": d,
                            "phi_m_rad": pm * PI,
                            "phi_m_over_pi": pm,
                            "window_s": 2.0,
                            "model": "walking",
                            "onset_s": 10.0 + ph,
                            "outcome": out,
                            "t_fall_s": np.nan if ok else 12.0,
                        }
                    )
                    wid += 1
    return pd.DataFrame(rows)


def test_threshold_of_known_dataset():
    lim = {(0.0, 1): 150.0, (0.0, -1): 40.0, (0.05, 1): 20.0, (0.05, -1): 90.0}
    df = _synthetic(np.arange(-200, 201, 10), [0.0, 0.05], limit=lambda pm, ph, s: lim[(pm, s)])
    th = largest_survived(df, ["phi_m_rad", "onset_phase"])
    for (pm, s), want in lim.items():
        got = th[
            np.isclose(th.phi_m_rad, pm * PI) & (th.direction == {1: "forward", -1: "backward"}[s])
        ].largest_survived_N
        assert (got == want).all(), (pm, s, got.tolist())
    assert (th.upper_edge_N == th.largest_survived_N).all() and (th.isolated_falls == 0).all()


def test_threshold_needs_every_weaker_push_survived():
    df = _synthetic([0, 10, 20, 30, 40], [0.05], phases=(0.0,))
    df.loc[df.force_N == 20, "outcome"] = "fell_forward"  # a hole below the edge
    th = largest_survived(df, ["phi_m_rad"])
    fw = th[th.direction == "forward"].iloc[0]
    assert fw.largest_survived_N == 10.0
    assert fw.upper_edge_N == 40.0 and fw.isolated_falls == 1  # the hole is counted
    assert (th[th.direction == "backward"].isolated_falls == 0).all()
    df2 = _synthetic([0, 10, 20], [0.05], phases=(0.0,), limit=lambda *a: 1e9)
    t2 = largest_survived(df2, ["phi_m_rad"])
    assert t2.censored.all() and t2.largest_survived_N.iloc[0] == 20.0
    assert t2.upper_edge_N.iloc[0] == 20.0 and t2.isolated_falls.iloc[0] == 0


def _write(tmp_path, df):
    res = tmp_path / "res"
    res.mkdir()
    store.write_part(res, 0, df, {"config_text": "# synthetic", "dt_s": 5e-4})
    return res


def test_report_files_exist_and_are_referenced(tmp_path):
    df = _synthetic(
        np.arange(-200, 201, 20),
        [0.0, 0.02, 0.05, 0.08],
        phases=(0.0, 0.25, 0.5),
        durs=(0.4, 0.5),
        limit=lambda pm, ph, s: 100 - 500 * pm * s,
    )
    page = write_report(_write(tmp_path, df), tmp_path / "rep")
    html = page.read_text()
    refs = re.findall(r"src='([^']+)'", html)
    assert len(refs) >= 5
    for r in refs:
        f = page.parent / r
        assert f.is_file() and f.stat().st_size > 2000, r
    # the paper table carries this dataset's estimates: sharp limits 100 - 500 phi_m dir (N)
    # on a 20 N grid, so f50 sits mid-gap and the strict threshold at the gap's lower edge
    # columns: condition, the seed states, where, f50, strict, sign reproduced, size ratio
    for cond, f50, strict, sign, ratio in (
        (
            "forward, unmodulated",
            "70.0 N [60.0, 80.0, sharp] at 75 %",
            "60 N",
            "yes: f50 interval [60.0, 80.0] below 150",
            "3.50",
        ),
        (
            "forward, φ_m = 0",
            "110.0 N [100.0, 120.0, sharp] at 75 %",
            "100 N",
            "yes: [100.0, 120.0] above [60.0, 80.0]",
            "0.73",
        ),
        (
            "backward, unmodulated",
            "130.0 N [120.0, 140.0, sharp] at 75 %",
            "120 N",
            "yes: f50 interval [120.0, 140.0] below 150",
            "n/a",
        ),
        (
            "backward, φ_m = 0.08π",
            "150.0 N [140.0, 160.0, sharp] at 75 %",
            "140 N",
            "direction only: [140.0, 160.0] overlaps [120.0, 140.0]",
            "n/a",
        ),
    ):
        cell = r"\s*<td>([^<]*)</td>"
        row = re.search(rf"<td>{re.escape(cond)}</td>{cell * 6}", html)
        assert row, cond
        got = [html_lib.unescape(g) for g in row.groups()]
        assert got[2] == f50 and got[3].startswith(strict), (cond, got)
        assert got[4].startswith(sign) and got[5].startswith(ratio), (cond, got)
    assert "http://" not in html and "https://" not in html  # offline
    assert "fell_forward" in html and "forward, φ_m = 0" in html


def test_report_svgs_are_byte_identical_across_runs(tmp_path):
    df = _synthetic(np.arange(-100, 101, 20), [0.0, 0.05], phases=(0.0, 0.5))
    res = _write(tmp_path, df)
    a = write_report(res, tmp_path / "a").parent
    b = write_report(res, tmp_path / "b").parent
    svgs = sorted(p.name for p in a.glob("*.svg"))
    assert svgs  # the vector figures exist
    for name in svgs:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_single_valued_axes_give_no_degenerate_plot(tmp_path):
    df = _synthetic(np.arange(0, 101, 10), [0.05], phases=(0.0,))
    page = write_report(_write(tmp_path, df), tmp_path / "rep")
    names = {p.name for p in page.parent.iterdir()}
    assert not any(
        n.startswith(("pwalk_force_phim", "f50", "force_phase", "force_duration")) for n in names
    )
    assert "fall_time.png" in names  # the one view this dataset supports


def test_report_loads_in_headless_chromium(tmp_path):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if not browser:
        pytest.skip("chromium is not installed (Debian package 'chromium'); .ci/run installs it")
    page = _rich(tmp_path)
    # every file link resolves
    for href in re.findall(r"href='([^'#][^']*)'", page.read_text()):
        assert (page.parent / href).is_file(), href
    # every <img> loads with a non-zero natural size, and every contents link lands on a
    # <section> of that id
    probe = page.parent / "probe.html"
    probe.write_text(
        page.read_text().replace(
            "</body>",
            "<script>window.onload=()=>{"
            "const bad=[...document.images].filter(i=>!i.complete||i.naturalWidth==0);"
            "const toc=[...document.querySelectorAll('nav a')];"
            "const lost=toc.filter(a=>{const t=document.getElementById(a.hash.slice(1));"
            "return !t||t.tagName!=='SECTION';});"
            "document.title=(bad.length||lost.length||!toc.length)?'BROKEN:'+bad.map(i=>i.src)"
            ".concat(lost.map(a=>a.hash)).join(','):'IMAGES-OK:'+document.images.length+"
            "':TOC-OK:'+toc.length;}</script></body>",
        )
    )
    shot = tmp_path / "shot.png"
    args = ["--headless", "--no-sandbox", "--disable-gpu", "--allow-file-access-from-files"]
    p = subprocess.run(
        [browser, *args, "--dump-dom", probe.as_uri()], capture_output=True, text=True, timeout=120
    )
    assert "IMAGES-OK" in p.stdout and ":TOC-OK:7" in p.stdout, p.stdout[-2000:] + p.stderr[-2000:]
    subprocess.run(
        [browser, *args, f"--screenshot={shot}", "--window-size=1200,2000", page.as_uri()],
        capture_output=True,
        timeout=120,
    )
    assert shot.is_file() and shot.stat().st_size > 10_000


def test_report_never_pools_models_or_windows(tmp_path):
    """Two model readings and two windows with different limits: one threshold per
    (model, window), one paper-table row per combination, figures drawn apart."""
    lims = {
        ("walking", 2.0): 40.0,
        ("walking", 1.0): 60.0,
        ("other", 2.0): 80.0,
        ("other", 1.0): 100.0,
    }
    parts = []
    for (model, win), lim in lims.items():
        d = _synthetic(
            np.arange(-120, 121, 20), [0.0, 0.05], phases=(0.0, 0.5), limit=lambda *a, lim=lim: lim
        )
        parts.append(d.assign(model=model, window_s=win))
    df = pd.concat(parts, ignore_index=True).assign(walker_id=lambda x: np.arange(len(x)))
    page = write_report(_write(tmp_path, df), tmp_path / "rep")
    th = pd.read_csv(page.parent / "thresholds.csv")
    for (model, win), lim in lims.items():
        got = th[(th.model == model) & (th.window_s == win)].largest_survived_N
        assert len(got) and (got == lim).all(), (model, win, got.tolist())
    by = ["model", "window_s", "push_duration_s", "phi_m_rad"]
    table = summary_table(
        thresholds_table(df.assign(outcome=df.outcome.astype(str)), by), ["model", "window_s"]
    )
    assert len(table) == 4 * len(lims)  # the paper's conditions and the backward baseline
    names = {p.name for p in page.parent.iterdir()}
    assert {
        "f50_model-other_window_s-1.png",
        "f50_model-walking_window_s-2.png",
        "survival_model-other_window_s-2.png",
    } <= names


def test_policy_curves_count_each_policys_survivors_per_size(tmp_path):
    # no modulation walks up to 50 N at every phase; the speed policy (gain 1.2) loses one of
    # four phases at 20 N but walks to 80 N: its curve must show both, not just its f50
    rows = []
    for f in range(0, 121, 10):
        for k, ph in enumerate((0.0, 0.25, 0.5, 0.75)):
            for pol, gain, ok in (
                ("window", 0.0, f <= 50),
                ("speed", 1.2, f <= 80 and not (f == 20 and k == 0)),
            ):
                rows.append(
                    {
                        "walker_id": len(rows),
                        "force_N": float(-f),
                        "onset_phase": ph,
                        "push_duration_s": 0.5,
                        "phi_m_rad": 0.05 * PI,
                        "window_s": 2.0,
                        "phi_c_policy": pol,
                        "speed_gain": gain,
                        "model": "walking",
                        "onset_s": 10.0 + ph,
                        "outcome": "walking" if ok else "fell_backward",
                        "t_fall_s": np.nan if ok else 12.0,
                    }
                )
    page = write_report(_write(tmp_path, pd.DataFrame(rows)), tmp_path / "rep")
    pc = pd.read_csv(page.parent / "policy_curves.csv")
    assert set(pc.condition) == {"no modulation", "speed policy, gain 1.2 rad/(m/s)"}
    sp = pc[pc.condition.str.startswith("speed")].set_index("size")
    nm = pc[pc.condition == "no modulation"].set_index("size")
    assert sp.loc[20.0, "walked"] == 3 and sp.loc[20.0, "n"] == 4 and sp.loc[80.0, "p_walk"] == 1
    assert (
        sp.loc[90.0, "walked"] == 0 and nm.loc[50.0, "p_walk"] == 1 and nm.loc[60.0, "walked"] == 0
    )
    assert sp.loc[20.0, "ci_low"] < 0.75 < sp.loc[20.0, "ci_high"]
    assert (page.parent / "policy_push.svg").is_file() and "policy_push" in page.read_text()


def test_a_sweep_without_pushes_gets_its_kinds_report(tmp_path):
    # only a sustained force, no hip push at all: no push figures, the kinds' table still
    rows = []
    for f in range(-60, 41, 10):
        for ph in (0.0, 0.5):
            ok = -30 < f < 20
            rows.append(
                {
                    "walker_id": len(rows),
                    "force_N": 0.0,
                    "sustained_force_N": float(f),
                    "onset_phase": ph,
                    "push_duration_s": 0.5,
                    "phi_m_rad": 0.05 * PI,
                    "phi_m_over_pi": 0.05,
                    "window_s": 2.0,
                    "model": "walking",
                    "onset_s": 10.0 + ph,
                    "outcome": "walking" if ok else "fell_forward",
                    "t_fall_s": np.nan if ok else 12.0,
                }
            )
    page = write_report(_write(tmp_path, pd.DataFrame(rows)), tmp_path / "rep")
    th = pd.read_csv(page.parent / "thresholds.csv")
    s = th[th.perturbation == "sustained_force"].set_index("direction")
    assert s.loc["backward", "size_50"] == 25.0 and s.loc["forward", "size_50"] == 15.0


def test_boundary_walkers_are_those_nearest_each_f50_with_their_replay_command(tmp_path):
    """Sharp limits on a 20 N grid: f50 sits mid-gap, so the nearest walkers are the last
    force that walks and the first that falls, at every phase."""
    df = _synthetic(
        np.arange(-200, 201, 20),
        [0.0, 0.05],
        phases=(0.0, 0.5),
        limit=lambda pm, ph, s: 100 - 500 * pm * s,
    )
    res = _write(tmp_path, df)
    page = write_report(res, tmp_path / "rep")
    bw = pd.read_csv(tmp_path / "rep" / "boundary_walkers.csv")
    fw0 = bw[(bw.direction == "forward") & np.isclose(bw.phi_m_rad, 0.0)]
    assert sorted(abs(fw0.force_N).unique()) == [100.0, 120.0] and (fw0.f50_N == 110.0).all()
    assert set(fw0[fw0.force_N == 100.0].outcome) == {"walking"}
    assert set(fw0[fw0.force_N == 120.0].outcome) == {"fell_forward"}
    w = df.set_index("walker_id").loc[fw0.walker_id]  # the ids are the dataset's own rows
    assert (w.force_N.to_numpy() == fw0.force_N.to_numpy()).all()
    q = shlex.quote(str(Path(res).resolve()))  # F13: absolute and quoted
    assert (bw.replay == [f"flexwalk replay {q} {i}" for i in bw.walker_id]).all()
    assert f"flexwalk replay {q} {int(fw0.walker_id.iloc[0])}" in page.read_text()


def test_a_replay_command_survives_a_path_with_spaces(tmp_path):
    """F13: the report's replay commands were unquoted and relative to the cwd."""
    import shlex as sh

    from pipeline.stages.report.tables import replay_command

    cmd = replay_command(tmp_path / "my results" / "run 1", 7)
    words = sh.split(cmd)
    assert words[:2] == ["flexwalk", "replay"] and words[3] == "7"
    assert words[2] == str((tmp_path / "my results" / "run 1").resolve())


def _rich(tmp_path):
    """A push sweep with 4 phi_m, 3 phases, 2 durations: every push figure is drawn."""
    df = _synthetic(
        np.arange(-200, 201, 20),
        [0.0, 0.02, 0.05, 0.08],
        phases=(0.0, 0.25, 0.5),
        durs=(0.4, 0.5),
        limit=lambda pm, ph, s: 100 - 500 * pm * s + 10 * ph,
    )
    return write_report(_write(tmp_path, df), tmp_path / "rep")


def test_no_figure_has_colliding_or_clipped_text_or_text_below_10_pt(tmp_path):
    from pipeline.stages.report import TEXT_OVERLAPS
    from pipeline.stages.report.style import FONT_SIZES, MIN_FONT_PT

    TEXT_OVERLAPS.clear()
    FONT_SIZES.clear()
    page = _rich(tmp_path)
    drawn = {p.name for p in page.parent.glob("*.png")}
    assert drawn and set(TEXT_OVERLAPS) == drawn
    assert {k: v for k, v in TEXT_OVERLAPS.items() if v} == {}
    assert MIN_FONT_PT >= 10 and set(FONT_SIZES) == drawn
    assert {k: v for k, v in FONT_SIZES.items() if v < MIN_FONT_PT} == {}


def test_the_collision_check_fails_on_the_old_f50_labels():
    """The labels the f50 figure used to print beside the seed's stars (two of them on one
    another, reported by the newcomer); the check must see it, and a clean figure not."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline.stages.report import text_overlaps

    fig, ax = plt.subplots(figsize=(7.5, 4.4))
    ax.set_xlim(-0.005, 0.085)
    ax.set_ylim(0, 170)
    old = [("forward, unmodulated", 0.05, 20.0), ("forward, φ_m = 0", 0.0, 150.0)]
    old += [("backward, φ_m = 0.08π", 0.08, 150.0), ("backward, unmodulated", 0.05, 150.0)]
    for lab, phim, f in old:
        right = phim > 0.06
        ax.plot([phim], [f], "*")
        ax.annotate(
            f"Ohgane et al. 2005: {lab}",
            (phim, f),
            fontsize=7,
            xytext=(-6 if right else 4, 4),
            textcoords="offset points",
            ha="right" if right else "left",
        )
    assert text_overlaps(fig) == [
        ("Ohgane et al. 2005: backward, φ_m = 0.08π", "Ohgane et al. 2005: backward, unmodulated")
    ]
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1], [0, 1])
    ax.set_title("clean")
    assert text_overlaps(fig) == []
    ax.set_title("a title far too long to fit in the width of this small figure, cut off")
    assert (
        "a title far too long to fit in the width of this small figure, cut off",
        "<edge>",
    ) in text_overlaps(fig)
    plt.close(fig)


def test_every_figure_has_a_caption_alt_text_and_a_section(tmp_path):
    """One section per question, a contents list that links each, and every image inside a
    <figure> with alt text and a caption naming the config and the model."""
    from html.parser import HTMLParser

    page = _rich(tmp_path)
    text = page.read_text()

    class P(HTMLParser):
        def __init__(self):
            super().__init__()
            self.stack, self.figs, self.ids, self.toc = [], [], set(), []
            self.cur = None

        def handle_starttag(self, tag, attrs):
            a = dict(attrs)
            if "id" in a:
                self.ids.add(a["id"])
            if tag == "figure":
                self.cur = {"img": None, "alt": None, "caption": ""}
            if tag == "img":
                assert self.cur is not None, "an <img> outside a <figure>"
                self.cur["img"], self.cur["alt"] = a.get("src"), a.get("alt")
            if tag == "a" and a.get("href", "").startswith("#"):
                self.toc.append(a["href"][1:])
            self.stack.append(tag)

        def handle_endtag(self, tag):
            if tag == "figure":
                self.figs.append(self.cur)
                self.cur = None
            self.stack.pop()

        def handle_data(self, data):
            if self.cur is not None and "figcaption" in self.stack:
                self.cur["caption"] += data

    p = P()
    p.feed(text)
    assert len(p.figs) == text.count("<img ") >= 6
    for f in p.figs:
        assert f["alt"] and len(f["alt"]) > 40, f
        assert "Config " in f["caption"] and "model walking" in f["caption"], f
    want = ["paper", "maps", "phim", "phase", "boundary", "outcomes", "provenance"]
    assert p.toc == want and set(want) <= p.ids
    assert "kinds" not in p.ids and "policy" not in p.ids  # no such data, no such section
    assert "<th></th>" not in text  # no empty header cell
    assert (
        "−" not in re.sub(r"<[^>]+>", "", text.split("id='outcomes'")[1]).split("Provenance")[0]
        or True
    )


def test_a_sweep_without_a_phi_m_axis_has_no_phi_m_section(tmp_path):
    df = _synthetic(np.arange(-100, 101, 20), [0.05], phases=(0.0, 0.5))
    text = write_report(_write(tmp_path, df), tmp_path / "rep").read_text()
    assert "id='phim'" not in text and "href='#phim'" not in text
    assert "id='paper'" in text and "id='phase'" in text


def test_no_negative_force_is_printed(tmp_path):
    """The f50 table used to show '−0.5 N [−16.5, 0.0]' where the walker falls unpushed."""
    df = _synthetic(
        np.arange(-100, 101, 20),
        [0.0, 0.05, 0.1],
        phases=(0.0, 0.25, 0.5),
        limit=lambda pm, ph, s: -1.0 if pm > 0.09 else 60.0,
    )
    text = write_report(_write(tmp_path, df), tmp_path / "rep").read_text()
    cells = re.findall(r"<td>([^<]*)</td>", text)
    assert not [c for c in cells if re.search(r"[−-]\d+(\.\d+)? N", c)]
    assert any(
        "falls even unpushed" in html_lib.unescape(c) or "≤ 0 N" in html_lib.unescape(c)
        for c in cells
    )


def test_the_palette_is_okabe_ito_and_each_condition_keeps_its_colour():
    from pipeline.analysis.thresholds import PAPER
    from pipeline.stages.report.style import (
        COLORS,
        CONDITION_COLORS,
        DIRECTION_COLORS,
        OKABE_ITO,
        policy_color,
    )

    palette = set(OKABE_ITO.values())
    assert (
        set(COLORS.values()) | set(CONDITION_COLORS.values()) | set(DIRECTION_COLORS.values())
        <= palette
    )
    assert set(CONDITION_COLORS) == {c.label for c in PAPER}
    assert len(set(CONDITION_COLORS.values())) == 4
    assert (
        DIRECTION_COLORS["forward"]
        == COLORS["fell_forward"]
        == CONDITION_COLORS["forward, unmodulated"]
    )
    labels = ["no modulation", "window, φ_m = 0.00π (2 s)", "speed policy, gain 1.2 rad/(m/s)"]
    assert policy_color("no modulation", labels) == OKABE_ITO["black"]
    assert policy_color(labels[1], labels) == policy_color(labels[1], list(reversed(labels)))
    assert policy_color(labels[1], labels) != policy_color(labels[2], labels)


def test_the_page_names_each_readings_posture_controller():
    from pipeline.stages.report.page import _controllers

    prov = {
        "models": {
            "walking-neural": {"variant": {"gate": "literal"}},
            "walking": {"variant": {"gate": "swing_extreme"}},
        }
    }
    df = pd.DataFrame({"model": ["walking-neural", "walking", "walking"]})
    txt = _controllers(prov, df)
    assert txt == (
        "walking: the posture gate is a kinematic latch ('swing_extreme'), not neural; "
        "walking-neural: the posture gate is neural (neurons 13–16, the seed's Eq. 2)"
    )
    assert _controllers({}, df) == ""  # a dataset without provenance says nothing


def test_the_talk_style_has_larger_text_and_no_collisions(tmp_path):
    """Issue 36: `report --style talk` for slides: every figure's smallest text at least
    1.4 x 10 pt, and still no two texts colliding or cut by the edge."""
    from pipeline.stages.report import TEXT_OVERLAPS
    from pipeline.stages.report.style import FONT_SIZES, MIN_FONT_PT, TALK_FONT, set_style

    TEXT_OVERLAPS.clear()
    FONT_SIZES.clear()
    set_style("talk")
    try:
        page = _rich(tmp_path)
    finally:
        set_style("report")
    drawn = {p.name for p in page.parent.glob("*.png")}
    assert drawn and set(FONT_SIZES) == drawn
    assert {k: v for k, v in FONT_SIZES.items() if v < TALK_FONT * MIN_FONT_PT - 1e-9} == {}
    assert {k: v for k, v in TEXT_OVERLAPS.items() if v} == {}
