"""Every Python block of README.md, docs/bring_your_own_algorithm.md and docs/learned_populations.md runs as
written (the snippets stay true)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "bring_your_own_algorithm.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
OTHER_DOCS = (ROOT / "README.md", ROOT / "docs" / "learned_populations.md")
OTHER_BLOCKS = [(d.name, i, b) for d in OTHER_DOCS
                for i, b in enumerate(re.findall(r"```python\n(.*?)```", d.read_text(encoding="utf-8"), flags=re.S))]


def test_the_doc_has_the_promised_snippets():
    text = DOC.read_text(encoding="utf-8")
    assert len(BLOCKS) >= 6
    for needle in ("make_vec", "stable_baselines3", "torchrl", "best_responses", "exact_gain", "recovery"):
        assert needle in text


@pytest.mark.parametrize("i", range(len(BLOCKS)))
def test_snippet_runs(i, capsys):
    if "torchrl" in BLOCKS[i]:
        pytest.importorskip("torchrl")
    exec(compile(BLOCKS[i], f"{DOC.name}[block {i}]", "exec"), {"__name__": "__doc_snippet__"})


def test_readme_has_its_api_block():
    assert any(name == "README.md" and "exploitability(game, eq, X0)" in b for name, _, b in OTHER_BLOCKS)


@pytest.mark.parametrize(("name", "i", "block"), OTHER_BLOCKS, ids=[f"{n}[{i}]" for n, i, _ in OTHER_BLOCKS])
def test_other_doc_snippet_runs(name, i, block):
    exec(compile(block, f"{name}[block {i}]", "exec"), {"__name__": "__doc_snippet__"})
