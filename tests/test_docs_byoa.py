"""Every Python block of docs/bring_your_own_algorithm.md runs as written (the snippets stay true)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "bring_your_own_algorithm.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)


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
