"""The repository explains itself: its docs exist, are linked, cover every MDP formula, and point nowhere outside."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCS = REPO / "docs"


def anchors(page: Path) -> set[str]:
    """GitHub-style anchors of a markdown page's headings."""
    out = set()
    for line in page.read_text().splitlines():
        m = re.match(r"#{1,6}\s+(.*)", line)
        if m:
            text = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower())
            out.add(text.replace(" ", "-"))
    return out


@pytest.mark.parametrize("page", ["design.md", "perception.md"])
def test_docs_exist_and_the_readme_links_them(page):
    assert (DOCS / page).is_file()
    assert f"](docs/{page}" in (REPO / "README.md").read_text()


def test_every_formula_of_mdp_has_its_section():
    """Each public function and class of envs/mdp.py cites a section of docs/design.md that exists."""
    tree = ast.parse((REPO / "envs" / "mdp.py").read_text())
    sections = anchors(DOCS / "design.md")
    public = [n for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and not n.name.startswith("_")]
    assert len(public) >= 10
    for node in public:
        cited = re.findall(r"docs/design\.md#([\w-]+)", ast.get_docstring(node) or "")
        assert cited, f"mdp.{node.name} cites no section of docs/design.md"
        assert set(cited) <= sections, f"mdp.{node.name} cites {cited}, docs/design.md has {sorted(sections)}"


def test_every_cited_section_exists():
    """Every ``docs/<page>.md#anchor`` cited in the code, the README and the docs is a heading of that page."""
    cited = set()
    for folder in ("envs", "agents", "bench", "docs"):
        for path in (REPO / folder).rglob("*"):
            if path.suffix in (".py", ".md"):
                cited |= set(re.findall(r"docs/(\w+\.md)#([\w-]+)", path.read_text()))
    cited |= set(re.findall(r"docs/(\w+\.md)#([\w-]+)", (REPO / "README.md").read_text()))
    for page, anchor in sorted(cited):
        assert (DOCS / page).is_file(), f"docs/{page} is cited but missing"
        assert anchor in anchors(DOCS / page), f"docs/{page}#{anchor} is cited but the page has no such heading"


def test_nothing_points_outside_the_repository():
    pattern = re.compile(r"DESIGN\.md|\.\./shared")
    hits = []
    for target in ("README.md", "docs", "envs", "agents", "bench"):
        paths = [REPO / target] if (REPO / target).is_file() else (REPO / target).rglob("*")
        for path in paths:
            if path.is_file() and path.suffix in (".py", ".md", ".toml", ".txt"):
                hits += [f"{path.relative_to(REPO)}:{i}" for i, line in enumerate(path.read_text().splitlines(), 1) if pattern.search(line)]
    assert not hits, f"references outside the repository: {hits}"


#: ``[text](target)`` of a markdown page, the target without its anchor; web links and pure anchors excluded.
RELATIVE_LINK = re.compile(r"\]\((?!https?://|mailto:|#)([^)#\s]+)(?:#[^)\s]*)?\)")


def test_every_relative_link_of_the_docs_names_a_file_that_exists():
    """The guides' and the README's links to other files of the repository (the built site shows the ones that leave
    docs/ as paths, docs/_hooks/site_text.py) lead to files that are there."""
    broken = []
    for page in [REPO / "README.md", *sorted(DOCS.rglob("*.md"))]:
        for target in RELATIVE_LINK.findall(page.read_text()):
            if not (page.parent / target).exists():
                broken.append(f"{page.relative_to(REPO)} → {target}")
    assert not broken, f"links to files that are not there: {broken}"
