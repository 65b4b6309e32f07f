"""The documents point at files that exist: every relative Markdown link and every backticked
repository path (one with a ``/``, e.g. ``results/paper/summary.md``) in README.md,
results/README.md, results/comparison.md and the configs' README resolves, relative to the
document or to the repository root. Generated folders (``runs/``) and patterns are skipped."""

from __future__ import annotations

import re
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ["README.md", "results/README.md", "results/comparison.md", "wpmpc_gym/configs/README.md"]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
PATH = re.compile(r"`([\w.\-]+(?:/[\w.\-]+)+/?)`")


def references(text: str) -> list[str]:
    out = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue  # a URL or an anchor in the same page
        out.append(unquote(target.split("#", 1)[0]))
    for target in PATH.findall(text):
        if target.startswith(("runs/", "wpmpc_gym.", "agents.", "experiments.")) or "/tmp" in target:
            continue  # generated output folders; dotted module names
        out.append(target)
    return out


@pytest.mark.parametrize("doc", DOCS)
def test_every_relative_link_and_path_resolves(doc):
    path = ROOT / doc
    refs = references(path.read_text())
    assert refs, f"{doc} has no links or paths: the patterns are broken"
    missing = [t for t in refs if not ((path.parent / t).exists() or (ROOT / t).exists())]
    assert not missing, f"{doc} refers to missing files: {missing}"
