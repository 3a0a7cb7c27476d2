"""The documentation a newcomer follows holds together: every relative link and image in
README.md and docs/ resolves (scripts/check_links.py, which CI can also run alone), the
README's quick start is the commands CI runs, and the README stays a first visit's read."""

import importlib.util
import re
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _checker():
    spec = importlib.util.spec_from_file_location("check_links", REPO / "scripts" / "check_links.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_relative_link_in_the_readme_and_docs_resolves():
    check = _checker()
    files = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]
    assert [p for f in files for p in check.broken_links(f)] == []


def test_the_link_checker_finds_a_missing_file_and_a_missing_heading(tmp_path, monkeypatch):
    check = _checker()
    monkeypatch.setattr(check, "REPO", tmp_path)
    (tmp_path / "b.md").write_text("# Where to go next\n")
    page = tmp_path / "a.md"
    page.write_text(
        "[x](nope.md) [y](b.md#nowhere) [z](b.md#where-to-go-next) `[code](skipped.md)`\n"
        "```\n[fenced](skipped.md)\n```\n[w](https://example.org/x.md)\n"
    )
    found = check.broken_links(page)
    assert len(found) == 2 and "no such file" in found[0] and "has no heading #nowhere" in found[1], found


def test_the_readme_quick_start_is_what_ci_runs_and_fits_a_first_visit():
    readme = (REPO / "README.md").read_text()
    quick = readme.split("## Quick start", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    commands = [line.split("#")[0].strip() for line in quick.splitlines()]
    assert commands == [
        "bash scripts/setup.sh && .venv/bin/ism-lab serve",
        "bash scripts/setup.sh --test && .venv/bin/python -m pytest -q",
    ]
    ci = (REPO / ".ci" / "run").read_text()
    # CI runs the README's two steps (with lint, format and types between them), the tests in an empty HOME
    assert re.search(r"^bash scripts/setup\.sh --test\n(.*\n)*HOME=\S+ \.venv/bin/python -m pytest -q\n", ci, re.M), ci
    assert len(readme.splitlines()) <= 200
