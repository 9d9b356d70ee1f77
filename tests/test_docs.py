"""The docs as a reader meets them: the specification stays a specification, every relative
link lands, and every study page names the commands that reproduce it."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "docs").glob("*/*.md")])
LINK = re.compile(r"\]\(([^)\s]+)\)")


def test_model_md_is_a_specification_with_contents():
    text = (ROOT / "docs" / "MODEL.md").read_text()
    assert len(text.encode()) <= 25_000
    assert "## Contents" in text
    for heading in ("Readings of the seed's formulas (R1–R18)", "Switches", "Readings that walk"):
        assert f"## {heading}" in text
    for page in ("mechanism", "neural-gate", "perturbations", "speed-policy", "limit-cycle"):
        assert f"(findings/{page}.md)" in text


def _anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    a = heading.strip().lower()
    a = re.sub(r"[^\w\- ]", "", a)
    return a.replace(" ", "-")


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_lands(doc):
    """Files exist; in-page anchors name a heading of the target."""
    bad = []
    for target in LINK.findall(doc.read_text()):
        if target.startswith(("http://", "https://", "mailto:")):
            continue
        path, _, frag = target.partition("#")
        dest = (doc.parent / path).resolve() if path else doc
        if not dest.exists():
            bad.append(target)
            continue
        if frag and dest.suffix == ".md":
            heads = re.findall(r"^#+ (.+)$", dest.read_text(), re.M)
            if frag not in {_anchor(h) for h in heads}:
                bad.append(target)
    assert bad == []


def test_the_anchor_rule_matches_githubs():
    assert (
        _anchor("Readings of the seed's formulas (R1–R18)")
        == "readings-of-the-seeds-formulas-r1r18"
    )


FINDINGS = sorted(p for p in (ROOT / "docs" / "findings").glob("*.md") if p.name != "README.md")


@pytest.mark.parametrize("page", FINDINGS, ids=lambda p: p.name)
def test_each_study_opens_with_the_commands_that_reproduce_it(page):
    """The Reproduce list comes first, and every config, script or reading it names exists."""
    from kernels.params import reading_names

    text = page.read_text()
    assert "## Reproduce" in text[:1500]  # before the study itself
    block = text.split("## Reproduce", 1)[1].split("\n## ", 1)[0]
    cmds = re.findall(r"^- `([^`]+)`", block, re.M)
    assert cmds
    for c in cmds:
        words = shlex.split(c)
        assert words[0] in ("flexwalk", "python", "make"), c
        for w in words:
            if w.endswith((".toml", ".py")) and "/" in w:
                assert (ROOT / w).is_file(), (page.name, w)
        if "--model" in words and not words[words.index("--model") + 1].isupper():  # FILE: see text
            assert words[words.index("--model") + 1] in reading_names(), c
    assert page.name in (ROOT / "docs" / "findings" / "README.md").read_text()


def test_every_script_that_writes_json_records_its_provenance():
    """Script outputs carry the commit, command and date, as datasets and figures do."""
    from pipeline.stages.provenance import script_provenance

    writers = [
        p
        for p in sorted((ROOT / "scripts").glob("*.py"))
        if re.search(r"write_text\(\s*json\.dumps", p.read_text())
        and p.name != "figures.py"  # figures.json records the same per figure
    ]
    assert len(writers) >= 7
    for p in writers:
        assert "script_provenance()" in p.read_text(), p.name
    prov = script_provenance()
    assert set(prov) == {"git_commit", "command", "date_utc", "flexwalk_version"}
    assert prov["command"].startswith("python ") and prov["date_utc"].endswith("Z")
