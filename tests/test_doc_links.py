"""Every relative link in ``README.md`` and ``docs/*.md`` points at a file that exists, and every
``#anchor`` (in the same page or another one) at a heading that exists, with GitHub's rules for
turning a heading into an anchor.  A moved section or a renamed heading breaks a link silently
on GitHub; here it fails a test that names the page, the link and what is missing.
"""

from __future__ import annotations

import re
import unicodedata
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]

_FENCE = re.compile(r"^\s*(```|~~~)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
_CODE_SPAN = re.compile(r"(`+)(.+?)\1")
_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_INLINE_LINK_TEXT = re.compile(r"!?\[([^\]]*)\]\([^)]*\)")


def _prose_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks."""
    lines, fenced = [], False
    for number, line in enumerate(text.splitlines(), 1):
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            lines.append((number, line))
    return lines


def github_anchor(heading: str) -> str:
    """The id GitHub gives a heading (github-slugger): the rendered text lower-cased, every
    character that is not a letter, digit, mark, space, hyphen or underscore dropped, and each
    space turned into a hyphen."""
    text = _INLINE_LINK_TEXT.sub(r"\1", heading).lower()
    kept = "".join(ch for ch in text if ch.isalnum() or ch in " -_" or unicodedata.category(ch).startswith("M"))
    return kept.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Every heading's anchor; a repeated heading gets -1, -2, ... as on GitHub."""
    seen: dict[str, int] = {}
    found = set()
    for _, line in _prose_lines(page.read_text(encoding="utf-8")):
        m = _HEADING.match(line)
        if not m:
            continue
        slug = github_anchor(m.group(2))
        if slug in seen:
            seen[slug] += 1
            slug = f"{slug}-{seen[slug]}"
        else:
            seen[slug] = 0
        found.add(slug)
    return found


def links(page: Path) -> list[tuple[int, str]]:
    """(line number, target) of every Markdown link and image outside code."""
    found = []
    for number, line in _prose_lines(page.read_text(encoding="utf-8")):
        # Drop code spans but keep link texts that are code (`[`x`](y)`) matchable.
        prose = _CODE_SPAN.sub("code", line)
        found += [(number, m.group(1)) for m in _LINK.finditer(prose)]
    return found


def test_the_anchor_rule_matches_githubs_for_headings_with_code_punctuation_and_repeats(tmp_path):
    assert (
        github_anchor("Operator commands without ros2cli: `wbt node`") == "operator-commands-without-ros2cli-wbt-node"
    )
    assert github_anchor("Several producers, time order (`--scene multi-producer`)") == (
        "several-producers-time-order---scene-multi-producer"
    )
    assert github_anchor("Model file (`params/default_model.yaml`, `wbt fit --out FILE`)") == (
        "model-file-paramsdefault_modelyaml-wbt-fit---out-file"
    )
    assert github_anchor("wbt_ros — rider well-being & trust") == "wbt_ros--rider-well-being--trust"
    page = tmp_path / "p.md"
    page.write_text("# A\n## Usage\n```\n## not a heading\n```\n## Usage\n", encoding="utf-8")
    assert anchors(page) == {"a", "usage", "usage-1"}


def test_links_are_found_outside_code_only(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("see [`x`](a.md#b) and ![img](f/i.png)\n`[no](c.md)`\n```\n[no](d.md)\n```\n", encoding="utf-8")
    assert links(page) == [(1, "a.md#b"), (1, "f/i.png")]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_and_anchor_resolves(page):
    problems = []
    for number, target in links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto: ...
            continue
        path_part, _, anchor = target.partition("#")
        dest = (page.parent / path_part).resolve() if path_part else page
        where = f"{page.relative_to(REPO)}:{number}: link {target!r}"
        if not dest.exists():
            problems.append(f"{where}: {path_part} does not exist")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            problems.append(f"{where}: no heading with anchor #{anchor} in {dest.relative_to(REPO)}")
        elif REPO not in dest.parents and dest != REPO:
            problems.append(f"{where}: points outside the repository")
    assert not problems, "\n".join(problems)


def test_the_docs_pages_are_all_linked_from_the_readme():
    readme_targets = {t.partition("#")[0] for _, t in links(REPO / "README.md")}
    unlinked = [p.name for p in PAGES[1:] if f"docs/{p.name}" not in readme_targets]
    assert not unlinked, f"README.md does not link to {unlinked}"
