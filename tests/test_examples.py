"""The ```python code blocks of README.md and docs/*.md run as written.

A block runs in a fresh namespace in an empty working directory. A block whose previous
non-blank line is ``<!-- slow -->`` is a long physics run (> ~30 s): it runs only with
``python -m pytest -m slow``.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SLOW_TAG = "<!-- slow -->"
_BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)


def code_blocks(path: Path) -> list[tuple[int, str, bool]]:
    """(line number, source, slow) of every ```python block of a Markdown file."""
    text = path.read_text(encoding="utf-8")
    out = []
    for m in _BLOCK.finditer(text):
        before = [line.strip() for line in text[:m.start()].splitlines() if line.strip()]
        out.append((text.count("\n", 0, m.start()) + 1, m.group(1), bool(before) and before[-1] == SLOW_TAG))
    return out


def _cases():
    for md in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for line, src, slow in code_blocks(md):
            marks = [pytest.mark.slow] if slow else []
            yield pytest.param(src, id=f"{md.relative_to(ROOT).as_posix()}:{line}", marks=marks)


def test_the_parser_sees_blocks_and_tags(tmp_path):
    md = tmp_path / "x.md"
    md.write_text("text\n```python\na = 1\n```\n\n<!-- slow -->\n\n```python\nb = 2\n```\n```bash\nls\n```\n")
    assert code_blocks(md) == [(2, "a = 1\n", False), (8, "b = 2\n", True)]


@pytest.mark.parametrize("source", list(_cases()))
def test_example_runs(source, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(source, "<example>", "exec"), {"__name__": "__example__"})
