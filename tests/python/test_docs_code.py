"""The code the documents show is the code that runs.

A fenced block right after a `<!-- code: PATH -->` line must stand in the file PATH (relative to
the repository), line for line (trailing white space ignored): docs/extending.md's worked
examples are kept in the tree (tests/test_extending.cpp builds its candidate source and tests it)
so that a guide cannot drift from the code it describes.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from conftest import ROOT

MARK = re.compile(r"^<!-- code: (\S+) -->\s*$")


def marked_blocks(doc: Path) -> list[tuple[int, str, list[str]]]:
    lines = doc.read_text().splitlines()
    out = []
    for i, line in enumerate(lines):
        m = MARK.match(line)
        if not m:
            continue
        assert i + 1 < len(lines) and lines[i + 1].startswith("```"), f"{doc.name}:{i + 1}: no fenced block after the mark"
        body = []
        for j in range(i + 2, len(lines)):
            if lines[j].startswith("```"):
                break
            body.append(lines[j].rstrip())
        else:
            raise AssertionError(f"{doc.name}:{i + 1}: the fenced block does not end")
        out.append((i + 1, m.group(1), body))
    return out


def contains(haystack: list[str], needle: list[str]) -> bool:
    n = len(needle)
    return any(haystack[k:k + n] == needle for k in range(len(haystack) - n + 1))


DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_marked_code_is_in_the_tree(doc):
    for line, path, body in marked_blocks(doc):
        target = ROOT / path
        assert target.is_file(), f"{doc.name}:{line}: {path} does not exist"
        code = [l.rstrip() for l in target.read_text().splitlines()]
        assert body, f"{doc.name}:{line}: empty block"
        assert contains(code, body), f"{doc.name}:{line}: the block is not in {path} as written"


def test_extending_guide_has_marked_examples():
    # The guide's three code examples are checked (the candidate source and the reuse weight).
    assert len(marked_blocks(ROOT / "docs" / "extending.md")) >= 4


def test_mismatch_is_found(tmp_path):
    doc = tmp_path / "d.md"
    doc.write_text("<!-- code: src/estimators/reuse_support.cpp -->\n```cpp\nint notThere();\n```\n")
    (line, path, body), = marked_blocks(doc)
    code = (ROOT / path).read_text().splitlines()
    assert not contains(code, body)
