"""What the README and docs/ point to is in the repository."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# a path into the repository's own folders, as the docs write them (`bench/agents.py`, docs/x.md)
PATH = re.compile(r"(?<![\w/.-])((?:docs|bench|scripts|tests|deploy|dgvf|agent|target|monitor|plant|recorder|\.ci)"
                  r"/[\w./-]*[\w])")
LINK = re.compile(r"\]\(([^)#\s]+)")   # markdown links and images


def referenced(text: str) -> set[str]:
    """Files named in the text: paths with an extension (Zenoh keys such as agent/i/coord have
    none) and link targets; another project's files (rmw_zenoh's `docs/design.md`) are left out."""
    text = re.sub(r"rmw_zenoh's `docs/design.md`", "", text)
    refs = {r for r in PATH.findall(text) if "." in r.rsplit("/", 1)[-1]}
    refs |= {r for r in LINK.findall(text) if "://" not in r}
    return {r.rstrip(".") for r in refs if "*" not in r and "<" not in r}


def test_every_file_the_docs_name_exists():
    missing = []
    for doc in DOCS:
        for ref in referenced(doc.read_text()):
            base = doc.parent if doc.parent != ROOT and not ref.startswith(("docs/", "bench/", "dgvf/")) else ROOT
            if not (base / ref).exists() and not (ROOT / ref).exists():
                missing.append(f"{doc.relative_to(ROOT)}: {ref}")
    assert missing == []


def test_nothing_points_outside_the_repository():
    for path in [*DOCS, *ROOT.glob("*/**/*.py")]:
        if ".venv" in path.parts or path == Path(__file__).resolve():
            continue
        text = path.read_text(errors="replace")
        for outside in ("../shared", "notes/", "DESIGN.md"):
            assert outside not in text, f"{path.relative_to(ROOT)} mentions {outside}"
