"""Every relative link of README.md, CONTRIBUTING.md and docs/*.md leads somewhere: the file
exists and, for a link into a Markdown file, the heading its ``#anchor`` names is there (as
GitHub spells anchors). The README's sections moved into docs/ (issue 30); a link left
pointing at an old section is named here."""

from __future__ import annotations

import re
from pathlib import Path

from test_docs_commands import DOCS, FENCE, ROOT

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
CODE = re.compile(r"`[^`\n]*`")


def prose(path: Path) -> list[tuple[int, str]]:
    """The lines of ``path`` outside fenced blocks, numbered from 1."""
    out, fenced = [], False
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if FENCE.match(line.strip()) or line.strip() == "```":
            fenced = not fenced
            continue
        if not fenced:
            out.append((n, line))
    return out


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, inline code and punctuation dropped (letters,
    digits, spaces, hyphens and underscores kept), each space a hyphen."""
    text = heading.replace("`", "").lower()
    return "".join(c for c in text if c.isalnum() or c in " -_").replace(" ", "-")


def anchors(path: Path) -> set[str]:
    found: set[str] = set()
    for _, line in prose(path):
        m = HEADING.match(line)
        if m:
            base = slug(m.group(2))
            name, k = base, 0
            while name in found:  # GitHub numbers repeated headings: name, name-1, name-2
                k += 1
                name = f"{base}-{k}"
            found.add(name)
    return found


def broken_links(paths) -> list[str]:
    problems = []
    for path in paths:
        for n, line in prose(path):
            for m in LINK.finditer(CODE.sub("", line)):
                target = m.group(1)
                if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
                    continue
                file, _, anchor = target.partition("#")
                dest = (path.parent / file).resolve() if file else path
                where = f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}:{n}"
                if not dest.exists():
                    problems.append(f"{where}: {target}: no such file")
                elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                    problems.append(f"{where}: {target}: {dest.name} has no heading #{anchor}")
    return problems


def test_every_relative_link_of_the_docs_leads_somewhere():
    problems = broken_links(DOCS)
    assert not problems, "\n".join(problems)


def test_a_missing_file_or_heading_is_named(tmp_path):
    (tmp_path / "b.md").write_text("# Title\n\n## The stand: the seed's experiment\n\n## Notes\n## Notes\n")
    doc = tmp_path / "a.md"
    doc.write_text("[ok](b.md#the-stand-the-seeds-experiment) [twice](b.md#notes-1) [here](#a)\n\n# A\n"
                   "[gone](c.md) [no](b.md#performance) `[code](nowhere.md)` [web](https://example.org/x)\n"
                   "```\n[fenced](nowhere.md)\n```\n")
    assert broken_links([doc]) == [f"{doc}:4: c.md: no such file", f"{doc}:4: b.md#performance: b.md has no "
                                   "heading #performance"]
