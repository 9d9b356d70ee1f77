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


CODE_NAME = re.compile(r"`((?:kernels|pipeline)(?:\.[A-Za-z_][A-Za-z0-9_]*)+)`")


@pytest.mark.parametrize("doc", [*DOCS, ROOT / "CHANGELOG.md"], ids=lambda p: p.name)
def test_every_code_name_a_doc_gives_exists(doc):
    """A `kernels.x.y` or `pipeline.x.y` in the docs names a module or an attribute of one
    (a renamed function leaves a dead name behind otherwise). The CHANGELOG may name what a
    change removed: there a name must have existed, so only the part up to its module is
    checked."""
    import importlib

    bad = []
    for name in sorted(set(CODE_NAME.findall(doc.read_text()))):
        parts = name.split(".")
        for k in range(len(parts), 0, -1):  # the longest importable prefix
            try:
                obj = importlib.import_module(".".join(parts[:k]))
            except ImportError:
                continue
            break
        else:
            bad.append(name)
            continue
        if doc.name == "CHANGELOG.md":
            continue
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                bad.append(name)
                break
            obj = getattr(obj, attr)
    assert not bad, f"{doc.name}: names that do not exist: {bad}"


def test_no_doc_links_out_of_the_repository():
    """The docs stand alone: no path into the steering folder beside the repository, and no
    pointer to an issue number a reader cannot open."""
    bad = []
    for doc in DOCS:
        for k, line in enumerate(doc.read_text().splitlines(), 1):
            if re.search(
                r"(?<![\w/])(\.\./)?shared/(findings|seed)/|\bissue \d+\b|the issue's", line
            ):
                bad.append(f"{doc.relative_to(ROOT)}:{k}")
    assert not bad, bad


def _config_models(path: Path) -> set[str]:
    """Every reading a config names (`model` keys at any depth, strings or lists)."""
    import tomllib

    out: set[str] = set()

    def walk(x):
        if isinstance(x, dict):
            for k, v in x.items():
                if k == "model":
                    out.update([v] if isinstance(v, str) else [m for m in v if isinstance(m, str)])
                else:
                    walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)

    walk(tomllib.loads(path.read_text()))
    return out


@pytest.mark.parametrize("page", FINDINGS, ids=lambda p: p.name)
def test_each_study_names_its_readings_and_its_commands_run_them(page):
    """A study says in its first lines which readings its numbers are on, and every config
    its commands sweep runs only those (or the command names its own --model); a
    `flexwalk` command without --model runs the default, which the page must then name."""
    from kernels.params import DEFAULT_READING, load_reading

    text = page.read_text()
    m = re.search(r"^Readings?: (.+?)(?:\n\n|\Z)", text[:2000], re.M | re.S)
    assert m, f"{page.name}: no 'Readings:' paragraph in its first lines"
    line = m.group(1)
    named = set(re.findall(r"`([\w-]+)`", line)) - {"params"}
    assert named, line
    for r in named:
        load_reading(r)  # a real reading
    block = text.split("## Reproduce", 1)[1].split("\n## ", 1)[0]
    for c in re.findall(r"^- `([^`]+)`", block, re.M):
        words = shlex.split(c)
        if "--model" in words:
            continue  # the command picks its reading
        for w in words:
            if w.endswith(".toml") and (ROOT / w).is_file():
                models = {Path(m).stem.split("-mu")[0] if m.endswith(".toml") else m
                          for m in _config_models(ROOT / w)}  # fmt: skip
                assert models <= named, (page.name, w, models - named)
        if words[:2] in (["flexwalk", "simulate"], ["flexwalk", "cycle"], ["flexwalk", "neutral"]):
            assert DEFAULT_READING in named, (page.name, c)


SCRIPTS = sorted((ROOT / "scripts").glob("*.py"))


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_every_script_imports_and_says_how_to_run_it(script, monkeypatch, capsys):
    """Issue 37, F5: scripts the docs name ended in ImportError (`from pipeline import
    store`). Each imports as a module (its top-level imports resolve), has a docstring that
    says how to run it, and one with an argparse command line answers --help."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"script_{script.stem}", script)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert (mod.__doc__ or "").strip(), script.name
    if "argparse" in script.read_text() and hasattr(mod, "main"):
        monkeypatch.setattr("sys.argv", [script.name, "--help"])
        with pytest.raises(SystemExit) as e:
            mod.main()
        assert e.value.code == 0 and "usage" in capsys.readouterr().out.lower()
